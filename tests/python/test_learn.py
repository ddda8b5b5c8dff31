"""clothtool.learn and the Table II experiment on a small simulated dataset: single-fold
recordings of the built-in corner and half folds (different seeds), a randomised set,
and one recording whose header promises a path it does not follow."""

import csv
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import clothtool

pytest.importorskip("sklearn")
from clothtool import learn  # noqa: E402
from clothtool.experiments import table2  # noqa: E402


def _simulate(path: pathlib.Path, trace: str, seed: int, max_offset: float) -> None:
    rec = clothtool.simulate(trace, seed=seed, max_offset=max_offset)
    clothtool.write(path, rec)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """train/: 2 corner + 2 half folds, small offsets; randomized/: 1 + 1, the default
    ±0.15 m offsets; wrong/: a corner fold whose header says FL -> FO_H -> FO_H2."""
    root = tmp_path_factory.mktemp("learn")
    train, rand, wrong = root / "train", root / "randomized", root / "wrong"
    for d in (train, rand, wrong):
        d.mkdir()
    for seed in (1, 2):
        _simulate(train / f"corner_{seed}.xml", "corner_fold", seed, 0.02)
        _simulate(train / f"half_{seed}.mcap", "half_fold", seed, 0.02)
    _simulate(rand / "corner_7.xml", "corner_fold", 7, 0.15)
    _simulate(rand / "half_8.xml", "half_fold", 8, 0.15)
    rec = clothtool.read(train / "corner_1.xml")
    header = rec.header
    header["task"]["path"] = ["FL", "FO_H", "FO_H2"]
    header["task"]["sequence"] = "2PM_2PCM"
    fake = clothtool.Recording(
        header,
        rec.positions,
        t_ns=rec.t_ns,
        grasp_positions=rec.grasp_positions,
        grasped=rec.grasped,
    )
    clothtool.write(wrong / "fake.xml", fake)
    return {"root": root, "train": train, "randomized": rand, "wrong": wrong}


def test_dataset_joins_features_and_labels(data):
    info = {}
    X, y, groups = learn.dataset(data["train"], "dgli", info=info)
    assert X.shape == (len(y), 28) and X.dtype == np.float64
    assert set(y) == {"FL", "FO_1C", "FO_H"}
    assert info["summary"]["recordings"] == 4
    assert info["summary"]["following"] == 4
    assert info["summary"]["frames"] == len(y)
    # Two released intervals per single-fold recording, 7 flat frames each.
    assert info["summary"]["intervals"] == 8
    assert (y == "FL").sum() == 4 * 7
    assert len(set(groups)) == 4
    assert all(g.endswith((".xml", ".mcap")) for g in groups)
    assert info["label_names"] == clothtool.label_names()
    # The rows are those of extract_dgli for the same (recording, frame).
    lab = clothtool.label_frames(data["train"])
    feats = clothtool.extract_dgli(data["train"])
    r, f = lab["recording"][0], lab["frame"][0]
    row = np.flatnonzero((feats["recording"] == r) & (feats["frame"] == f))[0]
    np.testing.assert_array_equal(X[0], feats["features"][row])


def test_other_representations_have_their_widths(data):
    Xb, yb, _ = learn.dataset(data["train"], "border")
    Xi, yi, _ = learn.dataset(data["train"], "image", image_size=16)
    assert Xb.shape[1] == 3 * 76 and Xi.shape[1] == 16 * 16
    assert len(yb) == len(yi)
    assert set(np.unique(Xi)) <= {0.0, 1.0}
    with pytest.raises(ValueError, match="repr must be one of"):
        learn.dataset(data["train"], "pixels")


def test_a_recording_off_its_path_is_excluded_by_name(data):
    info = {}
    X, y, groups = learn.dataset(data["wrong"], info=info)
    assert len(y) == 0 and X.shape[0] == 0
    (name, why), = info["excluded"]
    assert name.endswith("fake.xml")
    assert why == "1 manipulation after cleaning (0 corrections removed), the intended path has 2"


def test_fit_predict_and_estimators(data):
    X, y, _ = learn.dataset(data["train"])
    model = learn.fit(X, y, random_state=0)
    assert (learn.predict(model, X) == y).mean() == 1.0
    assert learn.predict(model, X[:0]).shape == (0,)
    tree = learn.fit(X, y, "sklearn.tree.DecisionTreeClassifier")
    assert type(tree).__name__ == "DecisionTreeClassifier"
    again = learn.make_estimator(tree)
    assert again is not tree and not hasattr(again, "classes_")
    with pytest.raises(ValueError, match="classifier"):
        learn.make_estimator("sklearn.nothing.Here")


def test_the_signature_labeller_needs_no_training(data):
    y, y_sig, groups = learn.signature_labels(data["train"])
    _, y_again, groups_again = learn.dataset(data["train"])
    np.testing.assert_array_equal(y, y_again)
    np.testing.assert_array_equal(groups, groups_again)
    assert set(y_sig) <= set(clothtool.label_names())
    flat = y == "FL"
    # A cloth lying flat has the FL signature (footprint 1, 4 corners, aspect 1, 1 layer).
    assert (y_sig[flat] == "FL").mean() >= 0.9, list(zip(y[flat], y_sig[flat]))


def _clothtool_bin() -> pathlib.Path:
    """$CLOTHTOOL_BIN, else the debug binary (built with cargo if missing)."""
    env = os.environ.get("CLOTHTOOL_BIN")
    if env:
        return pathlib.Path(env)
    root = pathlib.Path(__file__).resolve().parents[2]
    binary = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", root / "target")) / "debug" / "clothtool"
    if not binary.exists():
        subprocess.run(["cargo", "build", "--bin", "clothtool"], cwd=root, check=True)
    return binary


def _read_csv(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def test_label_all_writes_a_csv_beside_each_recording(data, tmp_path):
    X, y, _ = learn.dataset(data["train"])
    model = learn.fit(X, y, random_state=0)
    written = learn.label_all([data["randomized"], data["wrong"]], model)
    assert [os.path.basename(p) for p in written] == [
        "corner_7.xml.labels.csv", "half_8.xml.labels.csv", "fake.xml.labels.csv"]
    for path, rec in zip(written, ["randomized/corner_7.xml", "randomized/half_8.xml",
                                   "wrong/fake.xml"]):
        r = clothtool.read(data["root"] / rec)
        rows = _read_csv(path)
        assert rows[0] == ["recording", "frame", "time_s", "label"]
        assert len(rows) == len(r) + 1
        assert {row[0] for row in rows[1:]} == {os.path.basename(rec)}
        assert [int(row[1]) for row in rows[1:]] == list(range(len(r)))
        np.testing.assert_array_equal([float(row[2]) for row in rows[1:]], r.t_ns * 1e-9)
        assert {row[3] for row in rows[1:]} <= set(model.classes_)
    leftovers = [p for d in (data["randomized"], data["wrong"]) for p in os.listdir(d)
                 if p.endswith(".tmp")]
    assert leftovers == []
    # The labels files do not count as recordings in later walks.
    assert clothtool.collect_recordings([data["randomized"]]) == [
        str(data["randomized"] / "corner_7.xml"), str(data["randomized"] / "half_8.xml")]
    # A second run refuses to replace them, and writes nothing.
    before = pathlib.Path(written[0]).read_bytes()
    with pytest.raises(FileExistsError, match="labels.csv: exists"):
        learn.label_all(data["randomized"], model)
    assert pathlib.Path(written[0]).read_bytes() == before
    assert learn.label_all(data["randomized"], model, overwrite=True) == written[:2]


def test_label_all_writes_a_labels_channel_beside_mcap_recordings(data, tmp_path):
    from mcap.reader import make_reader

    X, y, _ = learn.dataset(data["train"])
    model = learn.fit(X, y, random_state=0)
    d = tmp_path / "mcap"
    d.mkdir()
    rec_path = d / "half_1.mcap"
    rec_path.write_bytes((data["train"] / "half_1.mcap").read_bytes())
    original = rec_path.read_bytes()
    written = learn.label_all(d, model)
    assert written == [str(rec_path) + ".labels.csv", str(rec_path) + ".labels.mcap"]
    assert rec_path.read_bytes() == original, "the recording is never modified"
    rec = clothtool.read(rec_path)
    rows = _read_csv(written[0])
    feats = clothtool.extract_dgli(rec_path)
    expected = model.predict(feats["features"])
    assert [r[3] for r in rows[1:]] == list(expected)
    with open(written[1], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()}
        assert topics == {"/labels"}
        assert summary.statistics.message_count == len(rec)
        msgs = [(m.log_time, json.loads(m.data)) for _, _, m in reader.iter_messages()]
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert [t for t, _ in msgs] == list(rec.t_ns)
    assert [m["frame"] for _, m in msgs] == list(range(len(rec)))
    assert [m["label"] for _, m in msgs] == list(expected)
    assert msgs[3][1]["timestamp"] == {"sec": int(rec.t_ns[3]) // 10**9,
                                       "nsec": int(rec.t_ns[3]) % 10**9}
    assert meta["clothtool.labels"]["recording"] == "half_1.mcap"
    assert meta["clothtool.labels"]["frames"] == str(len(rec))


def test_an_exported_forest_predicts_in_rust_as_sklearn_does(data, tmp_path):
    X, y, _ = learn.dataset(data["train"])
    # Every frame of the randomised set too: states the forest was not trained on.
    every = clothtool.extract_dgli([data["train"], data["randomized"]])["features"]
    for name, est in [("forest", "sklearn.ensemble.RandomForestClassifier"),
                      ("tree", "sklearn.tree.DecisionTreeClassifier"),
                      ("extra", "sklearn.ensemble.ExtraTreesClassifier")]:
        model = learn.fit(X, y, est, random_state=0)
        path = learn.export_model(model, tmp_path / f"{name}.json")
        doc = json.loads(pathlib.Path(path).read_text())
        assert (doc["format"], doc["version"], doc["repr"]) == ("clothtool.forest", 1, "dgli")
        assert doc["n_features"] == 28 and doc["classes"] == list(model.classes_)
        for rows in (X, every):
            got = clothtool.forest_predict(path, rows)
            assert got == list(model.predict(rows)), name
    # A pipeline with only passthrough steps exports; one that scales does not.
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler

    forest = learn.fit(X, y, random_state=1)
    pipe = Pipeline([("id", "passthrough"), ("rf", forest)])
    path = learn.export_model(pipe, tmp_path / "pipe.json")
    assert clothtool.forest_predict(path, every) == list(forest.predict(every))
    with pytest.raises(ValueError, match="transforms the features"):
        learn.export_model(Pipeline([("s", StandardScaler()), ("rf", forest)]).fit(X, y),
                           tmp_path / "scaled.json")
    with pytest.raises(TypeError, match="cannot export"):
        learn.export_model(learn.fit(X, y, "sklearn.neighbors.KNeighborsClassifier"),
                           tmp_path / "knn.json")
    with pytest.raises(ValueError, match="the image representation has 16"):
        learn.export_model(forest, tmp_path / "image.json", repr="image", image_size=4)
    # Rust names the bad entry.
    doc = json.loads((tmp_path / "forest.json").read_text())
    doc["trees"][2]["nodes"][0]["left"] = 0
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(clothtool.ClothtoolError, match=r"bad.json: trees\[2\]\.nodes\[0\]\.left"):
        clothtool.forest_predict(tmp_path / "bad.json", X)
    with pytest.raises(clothtool.ClothtoolError, match="takes 28 features"):
        clothtool.forest_predict(tmp_path / "forest.json", X[:, :27])


def test_label_model_cli_writes_the_same_files(data, tmp_path):
    X, y, _ = learn.dataset(data["train"])
    model = learn.fit(X, y, random_state=0)
    path = learn.export_model(model, tmp_path / "forest.json")
    d = tmp_path / "cli"
    d.mkdir()
    for name in ("half_2.mcap", "corner_2.xml"):
        (d / name).write_bytes((data["train"] / name).read_bytes())
    exe = str(_clothtool_bin())
    out = subprocess.run([exe, "label", "--model", path, str(d)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "frames" in out.stdout and "labelled by" in out.stdout
    names = sorted(os.listdir(d))
    assert names == ["corner_2.xml", "corner_2.xml.labels.csv", "half_2.mcap",
                     "half_2.mcap.labels.csv", "half_2.mcap.labels.mcap"]
    for rec in ("corner_2.xml", "half_2.mcap"):
        rows = _read_csv(d / f"{rec}.labels.csv")
        feats = clothtool.extract_dgli(d / rec)
        assert [r[3] for r in rows[1:]] == list(model.predict(feats["features"]))
    # Again: refused (exit 1, nothing replaced); --overwrite replaces.
    again = subprocess.run([exe, "label", "--model", path, str(d)], capture_output=True, text=True)
    assert again.returncode == 1 and "exists" in again.stderr, again.stderr
    over = subprocess.run([exe, "label", "--model", path, "--overwrite", str(d)],
                          capture_output=True, text=True)
    assert over.returncode == 0, over.stderr
    # The Python path writes the same bytes for the CSV files.
    py = tmp_path / "py"
    py.mkdir()
    for name in ("half_2.mcap", "corner_2.xml"):
        (py / name).write_bytes((data["train"] / name).read_bytes())
    learn.label_all(py, path)
    for name in ("half_2.mcap.labels.csv", "corner_2.xml.labels.csv"):
        assert (py / name).read_text() == (d / name).read_text()


def test_a_separable_dataset_scores_one():
    names = ["A", "B", "C"]
    y = np.array(names * 20)
    X = (y[:, None] == np.array(names)[None, :]).astype(float)
    groups = np.array([f"rec{i % 5}" for i in range(len(y))])  # every recording has every label
    for by in ("frame", "demonstration"):
        run = table2.run_protocol(
            X, y, groups, X[:9], y[:9], by=by, repetitions=3, label_names=names,
            make=lambda s: learn.make_estimator(None, random_state=s))
        assert run["test"] == [1.0, 1.0, 1.0]
        assert run["randomized"] == [1.0, 1.0, 1.0]
        assert np.trace(run["confusion_randomized"]) == 27
    stat = table2.mean_std([0.5, 1.0])
    assert stat == {"mean": 0.75, "std": 0.25}


def test_table2_runs_end_to_end(data, tmp_path):
    out = tmp_path / "results"
    proc = subprocess.run(
        [sys.executable, "-m", "clothtool.experiments.table2",
         "--train", str(data["train"]), "--randomized", str(data["randomized"]),
         "--out", str(out), "--repetitions", "2", "--image-size", "16"],
        capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    for r in ("dgli", "border", "image"):
        for by in ("frame", "demonstration"):
            assert f"[{r}] {by} split 2/2: test " in proc.stderr
    for by in ("frame", "demonstration"):
        for which in ("test", "randomized"):
            assert (out / f"confusion_{by}_{which}_signatures.png").is_file()
    md = (out / "table2.md").read_text()
    assert md == proc.stdout
    assert "## random 67/33 frame split" in md and "## split by demonstration" in md
    assert "| | dGLI | normalised border | image | signatures (no training) |" in md
    assert md.count("| test split |") == 2 and md.count("| randomised P&R set |") == 2
    assert "[signatures] frame split: test " in proc.stderr
    res = json.loads((out / "table2.json").read_text())
    for by in ("frame", "demonstration"):
        sig = res["runs"][by]["signatures"]
        assert len(sig["test"]) == 2 and all(0.0 <= a <= 1.0 for a in sig["test"] + sig["randomized"])
    assert res["label_names"] == clothtool.label_names()
    assert res["datasets"]["train"]["summary"]["following"] == 4
    for by in ("frame", "demonstration"):
        for r in ("dgli", "border", "image"):
            runs = res["runs"][by][r]
            assert len(runs["test"]) == 2 and len(runs["randomized"]) == 2
            assert all(0.0 <= a <= 1.0 for a in runs["test"] + runs["randomized"])
            cell = res["table"][by][r]["test"]
            assert 0.0 <= cell["mean"] <= 1.0 and cell["std"] >= 0.0
            k = len(res["label_names"])
            assert np.asarray(runs["confusion_test"]).shape == (k, k)
            for which in ("test", "randomized"):
                png = out / f"confusion_{by}_{which}_{r}.png"
                assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_table2_rejects_bad_arguments(tmp_path):
    with pytest.raises(SystemExit):
        table2.parse_args(["--train", "x", "--out", str(tmp_path), "--reprs", "pixels"])
    with pytest.raises(ValueError, match="classifier"):
        table2._estimator_factory("nope.Nope", {})
    for bad in ("0", "-2"):
        with pytest.raises(SystemExit):
            table2.parse_args(["--train", "x", "--out", str(tmp_path), "--jobs", bad])


def test_table2_jobs_run_the_forest_on_threads_with_the_same_results(data):
    X, y, groups = learn.dataset(data["train"], "dgli")
    names = clothtool.label_names()
    runs = {}
    for jobs in (1, 2):
        make = table2._estimator_factory(learn.DEFAULT_ESTIMATOR, {}, jobs)
        assert make(0).get_params()["n_jobs"] == jobs
        runs[jobs] = table2.run_protocol(X, y, groups, None, None, make=make,
                                         label_names=names, repetitions=2)
    assert runs[1]["test"] == runs[2]["test"]
    assert (runs[1]["confusion_test"] == runs[2]["confusion_test"]).all()
    # a classifier's own n_jobs is kept
    make = table2._estimator_factory(learn.DEFAULT_ESTIMATOR, {"n_jobs": 1}, 2)
    assert make(0).get_params()["n_jobs"] == 1


def _corner_fold_with_a_correction() -> "clothtool.Trace":
    """The built-in corner fold, then the right hand reaches c2, pinches it for 0.4 s
    while moving 1 cm, lets go and returns: a corrective grasp made by the (scripted)
    demonstrator, through the solver."""
    t = clothtool.Trace.builtin("corner_fold")
    dt = 1 / 120
    times, pos = list(t.times), list(t.positions)
    ori, trig = list(t.orientations), list(t.triggers)
    left, rest, o = t.positions[-1, 0], t.positions[-1, 1], t.orientations[-1]
    c2 = np.array([0.25, 0.25, 0.01], dtype=np.float32)
    nudge = np.array([0.01, 0.0, 0.0], dtype=np.float32)

    def add(start, length, right, trigger):
        for x in np.arange(start, start + length, dt):
            s = (x - start) / length
            times.append(x)
            pos.append(np.stack([left, right(s)]))
            ori.append(o)
            trig.append([0.0, trigger])
        return start + length

    at = t.times[-1] + dt
    at = add(at, 0.6, lambda s: rest + (c2 - rest) * s, 0.0)
    at = add(at, 0.4, lambda s: c2 + nudge * s, 1.0)
    at = add(at, 0.6, lambda s: c2 + nudge + (rest - c2 - nudge) * s, 0.0)
    add(at, 2.0, lambda s: rest, 0.0)
    return clothtool.Trace.from_arrays(
        np.array(times), np.array(pos, dtype=np.float32),
        orientations=np.array(ori, dtype=np.float32), triggers=np.array(trig, dtype=np.float32))


def test_a_simulated_correction_is_removed(tmp_path):
    rec = clothtool.simulate(_corner_fold_with_a_correction())
    held = rec.grasped.any(axis=1)
    starts = np.flatnonzero(held[1:] & ~held[:-1]) + 1
    assert len(starts) == 2, "the fold and the correction"
    path = tmp_path / "01_1PC_00.xml"  # the file name gives the path: FL -> FO_1C
    clothtool.write(path, rec)
    lab = clothtool.label_frames(path)
    assert lab["summary"] == {"recordings": 1, "following": 1, "intervals": 2,
                              "frames": len(lab["label"]), "corrections": 1}
    assert set(lab["label"]) == {"FL", "FO_1C"}
    assert not np.isin(lab["frame"], np.flatnonzero(held)).any(), "held frames are not labelled"
    # Without cleaning, the correction counts as a second manipulation: excluded.
    raw = clothtool.label_frames(path, min_grasp=0.0, min_travel=0.0)
    (name, why), = raw["excluded"]
    assert why == "2 manipulations after cleaning (0 corrections removed), the intended path has 1"


def test_table2_takes_another_classifier(data, tmp_path, capsys):
    out = tmp_path / "knn"
    code = table2.main([
        "--train", str(data["train"]), "--out", str(out), "--repetitions", "1",
        "--reprs", "dgli", "--splits", "demonstration", "--no-signatures",
        "--classifier", "sklearn.neighbors.KNeighborsClassifier",
        "--classifier-params", '{"n_neighbors": 1}'])
    assert code == 0
    res = json.loads((out / "table2.json").read_text())
    assert res["settings"]["classifier"] == "sklearn.neighbors.KNeighborsClassifier"
    assert res["table"]["frame"]["dgli"] == {"test": None, "randomized": None}
    assert 0.0 <= res["table"]["demonstration"]["dgli"]["test"]["mean"] <= 1.0
    assert res["table"]["demonstration"]["dgli"]["randomized"] is None
    assert sorted(p.name for p in out.glob("*.png")) == ["confusion_demonstration_test_dgli.png"]
    assert "[dgli] demonstration split 1/1: test " in capsys.readouterr().err

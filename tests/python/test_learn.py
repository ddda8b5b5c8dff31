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


def test_label_all_writes_a_csv_beside_each_recording(data, tmp_path):
    X, y, _ = learn.dataset(data["train"])
    model = learn.fit(X, y, random_state=0)
    written = learn.label_all([data["randomized"], data["wrong"]], model)
    assert [os.path.basename(p) for p in written] == [
        "corner_7.xml.labels.csv", "half_8.xml.labels.csv", "fake.xml.labels.csv"]
    for path, rec in zip(written, ["randomized/corner_7.xml", "randomized/half_8.xml",
                                   "wrong/fake.xml"]):
        frames = len(clothtool.read(data["root"] / rec))
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        assert rows[0] == ["frame", "time_s", "label"]
        assert len(rows) == frames + 1
        assert [int(r[0]) for r in rows[1:]] == list(range(frames))
        assert {r[2] for r in rows[1:]} <= set(model.classes_)
    leftovers = [p for d in (data["randomized"], data["wrong"]) for p in os.listdir(d)
                 if p.endswith(".tmp")]
    assert leftovers == []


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

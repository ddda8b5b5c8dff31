"""clothtool.generate, generate_plan, generate_one, write_generate_manifest and
generate_summary: the files (names, bytes, manifest.csv) of `clothtool generate` with the
same options, and errors that name the bad argument. The Dask version is tested in
test_dask.py."""

import csv
import inspect
import io
import re

import pytest

import clothtool
import clothtool.dask
from conftest import GENERATE_FILES, GENERATE_OPTIONS, folder_bytes, run_cli

OPTION_FUNCTIONS = (
    clothtool.generate,
    clothtool.generate_plan,
    clothtool.generate_one,
    clothtool.write_generate_manifest,
    clothtool.dask.generate,
)


@pytest.fixture(scope="module")
def local(generate_graph, tmp_path_factory):
    """clothtool.generate of GENERATE_OPTIONS: (out, rows)."""
    out = tmp_path_factory.mktemp("generate-py") / "out"
    rows = clothtool.generate(out, graph=generate_graph, **GENERATE_OPTIONS)
    return out, rows


def test_generate_writes_the_files_of_the_cli(local, cli_generated):
    out, _ = local
    mine, cli = folder_bytes(out), folder_bytes(cli_generated)
    assert sorted(mine) == sorted(cli) == sorted(GENERATE_FILES)
    for name in cli:
        assert mine[name] == cli[name], f"{name} differs from the CLI's"


def test_rows_are_the_manifest_with_the_reports(local):
    out, rows = local
    manifest = list(csv.DictReader(io.StringIO((out / "manifest.csv").read_text())))
    assert len(rows) == len(manifest) == 3
    for row, line in zip(rows, manifest):
        assert {k: str(v).lower() if isinstance(v, bool) else str(v)
                for k, v in row.items() if k in line} == line
        assert row["recording"] == str(out / row["file"])
        assert row["skipped"] is False and row["error"] is None
        assert row["reached"] is True and isinstance(row["corrected"], bool)
        assert row["missed"] == "" == line["missed"]  # why, in the check's words, on a miss
        assert row["duration"] > 1.0
        [m] = row["manipulations"]
        assert (m["grasp"], m["label"], m["reached"]) == ("PP_c", "FO_1C", True)
        assert isinstance(m["check"], str)  # the check's words on a miss, else empty
    assert [r["codes"] for r in rows] == ["1PC"] * 3
    assert [r["path"] for r in rows] == ["FL>FO_1C"] * 3
    assert [r["repetition"] for r in rows] == [1, 2, 3]
    header = clothtool.read(out / rows[0]["file"]).header
    assert header["task"]["path"] == ["FL", "FO_1C"]
    assert header["task"]["seed"] == rows[0]["seed"]


def test_summary_is_the_clis(local):
    _, rows = local
    text = clothtool.generate_summary(rows)
    assert "| PP_c | 3 | 100.0 % |" in text
    assert "3 demonstrations made (0 skipped as complete)" in text


def test_plan_lists_what_generate_makes(local, generate_graph):
    _, rows = local
    plan = clothtool.generate_plan(graph=generate_graph, **GENERATE_OPTIONS)
    assert [p["index"] for p in plan] == [0, 1, 2]
    for p, r in zip(plan, rows):
        for key in ("file", "sequence", "codes", "path", "seed", "repetition"):
            assert p[key] == r[key], key
        assert p["grasps"] == ["PP_c"] and p["folds"] == ["corner_to_centre"]
        assert p["pose"] is None
    pr = clothtool.generate_plan(graph=generate_graph, randomize_pose=True, count=2)
    assert len(pr) == 2 and all(set(p["pose"]) == {"offset", "yaw"} for p in pr)


def test_the_paper_protocol_plans_123_and_81_demonstrations():
    plan = clothtool.generate_plan()
    assert len(plan) == 19 * 3 + 66
    assert len({p["file"] for p in plan}) == len(plan)
    assert plan[0]["file"] == "01_1PC_1PC_1PC_1PC_01.xml"
    assert len(clothtool.generate_plan(randomize_pose=True)) == 81
    assert clothtool.generate_plan(format="mcap")[0]["file"].endswith(".mcap")


def test_one_at_a_time_on_one_thread_gives_the_same_files(local, generate_graph, tmp_path):
    out, rows = local
    plan = clothtool.generate_plan(graph=generate_graph, **GENERATE_OPTIONS)
    ones = [
        clothtool.generate_one(tmp_path, p["index"], threads=1, graph=generate_graph,
                               **GENERATE_OPTIONS)
        for p in plan
    ]
    for one, row in zip(ones, rows):
        assert {**one, "recording": None} == {**row, "recording": None}
    assert not (tmp_path / "manifest.csv").exists()
    path = clothtool.write_generate_manifest(tmp_path, ones, graph=generate_graph,
                                             **GENERATE_OPTIONS)
    assert path == str(tmp_path / "manifest.csv")
    assert folder_bytes(tmp_path) == folder_bytes(out)


def test_a_second_run_skips_complete_files(local, generate_graph, tmp_path):
    out, rows = local
    for name, data in folder_bytes(out).items():
        (tmp_path / name).write_bytes(data)
    before = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    again = clothtool.generate(tmp_path, graph=generate_graph, **GENERATE_OPTIONS)
    assert [r["skipped"] for r in again] == [True] * 3
    # Kept files are checked from their recordings: the same verdicts as when made.
    assert [r["reached"] for r in again] == [r["reached"] for r in rows]
    assert [r["corrected"] for r in again] == [None] * 3
    assert [r["file"] for r in again] == [r["file"] for r in rows]
    for p in tmp_path.glob("*.xml"):
        assert p.stat().st_mtime_ns == before[p.name]
    # The manifest says so, as the CLI's does after a resumed run.
    lines = list(csv.DictReader(io.StringIO((tmp_path / "manifest.csv").read_text())))
    assert [(line["corrected"], line["reached"], line["missed"]) for line in lines] == [
        ("", str(r["reached"]).lower(), r["missed"]) for r in rows]
    summary = clothtool.generate_summary(again)
    assert "(3 skipped as complete)" in summary
    assert "3 kept from an earlier run" in summary


def cli_defaults(clothtool_bin):
    """`clothtool generate --help`: flag (as a Python name) -> its default, as text."""
    text = run_cli(clothtool_bin, "generate", "--help").stdout
    defaults, flag = {}, None
    for line in text.splitlines():
        starts = re.match(r"^\s+(?:-\w, )?--([a-z-]+)", line)
        if starts:
            flag = starts.group(1).replace("-", "_")
        found = re.search(r"\[default: ([^\]]+)\]", line)
        if found and flag:
            defaults[flag] = found.group(1)
    return defaults


def test_defaults_are_the_clis(clothtool_bin):
    cli = cli_defaults(clothtool_bin)
    assert {"reps", "extra", "seed", "format", "count", "scene", "rate"} <= set(cli), cli
    for fn in OPTION_FUNCTIONS:
        params = inspect.signature(fn).parameters
        for name, text in cli.items():
            if name in params:
                default = params[name].default
                assert str(default) == text or (
                    isinstance(default, float) and default == float(text)
                ), f"{fn.__name__}({name}={default!r}), the CLI's default is {text}"
        assert params["randomize_pose"].default is False
        for name in ("labels", "grasp_types", "graph"):
            assert params[name].default is None, (fn.__name__, name)


def test_bad_options_raise_value_errors_naming_them(generate_graph, tmp_path):
    out = tmp_path / "out"
    cases = [
        (dict(format="csv"), 'format must be "xml" or "mcap", got "csv"'),
        (dict(reps=-1), "reps must be a non-negative integer.*got -1"),
        (dict(extra=-2), "extra must be a non-negative integer.*got -2"),
        (dict(randomize_pose=True, count=-1), "count must be a non-negative integer"),
        (dict(seed=-1), "seed must be an integer from 0 to"),
        (dict(rate=0.0), "rate must be a positive number of Hz, got 0"),
        (dict(rate=float("nan")), "rate must be a positive number"),
        (dict(threads=0), "threads must be at least 1"),
        (dict(reps=100_000), "over the limit of 100000"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ValueError, match=message):
            clothtool.generate(out, graph=generate_graph, **kwargs)
        if "threads" not in kwargs:
            with pytest.raises(ValueError, match=message):
                clothtool.generate_plan(graph=generate_graph, **kwargs)
            with pytest.raises(ValueError, match=message):
                clothtool.dask.generate(out, graph=generate_graph, **kwargs)
    assert not out.exists(), "a refused call created its output directory"


def test_an_output_directory_that_is_a_file_is_refused(generate_graph, tmp_path):
    file = tmp_path / "notes.txt"
    file.write_text("keep me")
    with pytest.raises(NotADirectoryError, match="notes.txt: not a directory"):
        clothtool.generate(file, graph=generate_graph, **GENERATE_OPTIONS)
    with pytest.raises(NotADirectoryError, match="notes.txt"):
        clothtool.generate_one(file, 0, graph=generate_graph, **GENERATE_OPTIONS)
    with pytest.raises(NotADirectoryError, match="notes.txt"):
        clothtool.dask.generate(file, graph=generate_graph, **GENERATE_OPTIONS)
    assert file.read_text() == "keep me"


def test_an_output_that_is_an_input_is_refused(generate_graph, tmp_path):
    # The graph file stored where the manifest would be written.
    out = tmp_path / "out"
    out.mkdir()
    graph = out / "manifest.csv"
    graph.write_bytes(generate_graph.read_bytes())
    with pytest.raises(ValueError, match=r"the manifest .*manifest\.csv is also graph .*"
                                         r"refusing to overwrite an input"):
        clothtool.generate(out, graph=graph, **GENERATE_OPTIONS)
    with pytest.raises(ValueError, match="refusing to overwrite an input"):
        clothtool.write_generate_manifest(out, [], graph=graph, **GENERATE_OPTIONS)
    # The output directory given as the graph file, spelled another way.
    with pytest.raises(ValueError, match="out .* is also graph"):
        clothtool.generate(out / "." / "manifest.csv", graph=graph, **GENERATE_OPTIONS)
    assert graph.read_bytes() == generate_graph.read_bytes()
    assert sorted(p.name for p in out.iterdir()) == ["manifest.csv"]


def test_other_bad_arguments_name_the_problem(local, generate_graph, tmp_path):
    _, rows = local
    with pytest.raises(clothtool.ClothtoolError, match="no-such-scene"):
        clothtool.generate(tmp_path, scene="no-such-scene", graph=generate_graph)
    with pytest.raises(clothtool.DatasetError, match="missing.json"):
        clothtool.generate_plan(graph=tmp_path / "missing.json")
    with pytest.raises(IndexError, match="index 3 is not in the plan, which has 3"):
        clothtool.generate_one(tmp_path, 3, graph=generate_graph, **GENERATE_OPTIONS)
    with pytest.raises(ValueError, match=r"rows\[0\] is 01_1PC_03.xml, the plan's "
                                         r"demonstration 0 is 01_1PC_01.xml"):
        clothtool.write_generate_manifest(tmp_path, rows[::-1], graph=generate_graph,
                                          **GENERATE_OPTIONS)
    with pytest.raises(ValueError, match="2 rows for a plan of 3"):
        clothtool.write_generate_manifest(tmp_path, rows[:2], graph=generate_graph,
                                          **GENERATE_OPTIONS)
    with pytest.raises(ValueError, match=r'rows\[0\] has no "manipulations"'):
        clothtool.generate_summary([{"file": "x.xml"}])
    assert not (tmp_path / "manifest.csv").exists()

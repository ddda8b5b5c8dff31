"""Issue 17 from Python: the same recording stored as XML and MCAP in one folder is read
once (the MCAP copy) by `clothtool.extract_dgli` and `clothtool.collect_recordings`, with
a note on stderr; `all_formats=True` reads both; same-named different recordings are
both read.

The binary (for `clothtool demo`) is $CLOTHTOOL_BIN, else target/debug/clothtool.
Needs: pytest, numpy, the clothtool package (`pip install .`).
"""

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import clothtool

ROOT = Path(__file__).resolve().parents[2]


def clothtool_bin() -> Path:
    env = os.environ.get("CLOTHTOOL_BIN")
    if env:
        return Path(env)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    binary = target / "debug" / "clothtool"
    if not binary.exists():
        subprocess.run(["cargo", "build", "--bin", "clothtool"], cwd=ROOT, check=True)
    return binary


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    """The README's first step: `clothtool demo` (corner_fold.xml and corner_fold.mcap)."""
    out = tmp_path_factory.mktemp("readme") / "clothtool-demo"
    subprocess.run(
        [str(clothtool_bin()), "demo", "--quiet", "--recording-only", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    assert (out / "corner_fold.xml").is_file() and (out / "corner_fold.mcap").is_file()
    return out


def test_the_readme_folder_gives_one_recordings_rows(demo, capsys):
    table = clothtool.extract_dgli([f"{demo}/"])
    assert table["features"].shape == (72, 28)
    assert [Path(f).name for f in table["files"]] == ["corner_fold.mcap"]
    err = capsys.readouterr().err
    assert f"skipped {demo / 'corner_fold.xml'}: the same recording as" in err, err
    assert "all_formats=True" in err

    both = clothtool.extract_dgli([demo], all_formats=True)
    assert both["features"].shape == (144, 28)
    # The copies hold the same frames, so the two halves are the same rows.
    np.testing.assert_array_equal(both["features"][:72], both["features"][72:])
    assert "skipped" not in capsys.readouterr().err

    listed = clothtool.collect_recordings([demo])
    assert [Path(f).name for f in listed] == ["corner_fold.mcap"]
    every = clothtool.collect_recordings([demo], all_formats=True)
    assert [Path(f).name for f in every] == ["corner_fold.mcap", "corner_fold.xml"]


def test_different_recordings_sharing_a_name_are_both_read(demo, tmp_path, capsys):
    shutil.copy(demo / "corner_fold.xml", tmp_path / "a.xml")
    rec = clothtool.read(demo / "corner_fold.xml")
    positions = rec.positions.astype(np.float64)
    positions[10, 0, 2] += 0.001
    other = clothtool.Recording(
        rec.header, positions, times=rec.t_ns / 1e9, triangles=rec.triangles,
        grasped=rec.grasped,
    )
    clothtool.write(tmp_path / "a.mcap", other)
    table = clothtool.extract_dgli(tmp_path)
    assert table["features"].shape[0] == 144
    err = capsys.readouterr().err
    assert "share a name but hold different recordings; reading both" in err, err

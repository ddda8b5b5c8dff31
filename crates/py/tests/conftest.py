"""Shared fixtures: the clothtool binary and recordings written by it.

scripts/test.sh builds the binary and exports CLOTHTOOL_BIN; run alone, the tests look for
target/debug/clothtool (build it with `cargo build`).
"""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def clothtool_bin() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("CLOTHTOOL_BIN", REPO / "target" / "debug" / "clothtool"))
    if not path.is_file():
        pytest.fail(
            f"clothtool binary not found at {path}: run `cargo build` or scripts/test.sh, "
            "or set CLOTHTOOL_BIN"
        )
    return path


def run_cli(binary: pathlib.Path, *args: str) -> subprocess.CompletedProcess:
    """Runs the CLI, failing the test with its stderr on a non-zero exit."""
    proc = subprocess.run(
        [str(binary), *args], capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        pytest.fail(f"clothtool {' '.join(args)} exited {proc.returncode}:\n{proc.stderr}")
    return proc


@pytest.fixture(scope="session")
def demo_dir(clothtool_bin, tmp_path_factory) -> pathlib.Path:
    """A folder holding the CLI's demo recording, corner_fold.xml."""
    out = tmp_path_factory.mktemp("demo")
    run_cli(clothtool_bin, "demo", "--recording-only", "--out", str(out))
    assert (out / "corner_fold.xml").is_file()
    return out


@pytest.fixture(scope="session")
def demo_xml(demo_dir) -> pathlib.Path:
    return demo_dir / "corner_fold.xml"


@pytest.fixture(scope="session")
def demo_rec(demo_xml):
    import clothtool

    return clothtool.read(demo_xml)


# `clothtool generate` on a one-edge graph (FL -PP_c-> FO_1C, the graph of
# tests/generate_cli.rs), so a demonstration takes seconds: 2 repetitions + 1 extra.
GENERATE_GRAPH = """{
  "status": "test: one edge",
  "start": "FL",
  "terminals": ["FO_1C"],
  "edges": [{"from": "FL", "to": "FO_1C", "grasps": ["PP_c"], "fold": "corner_to_centre"}]
}"""
GENERATE_OPTIONS = {"reps": 2, "extra": 1, "seed": 7}
GENERATE_FILES = ["01_1PC_01.xml", "01_1PC_02.xml", "01_1PC_03.xml", "manifest.csv"]


@pytest.fixture(scope="session")
def generate_graph(tmp_path_factory) -> pathlib.Path:
    path = tmp_path_factory.mktemp("graph") / "graph.json"
    path.write_text(GENERATE_GRAPH)
    return path


@pytest.fixture(scope="session")
def cli_generated(clothtool_bin, generate_graph, tmp_path_factory) -> pathlib.Path:
    """`clothtool generate` of GENERATE_OPTIONS over generate_graph: the reference files."""
    out = tmp_path_factory.mktemp("generate-cli") / "out"
    args = []
    for key, value in GENERATE_OPTIONS.items():
        args += [f"--{key}", str(value)]
    run_cli(clothtool_bin, "-q", "generate", "--out", str(out), "--graph", str(generate_graph),
            *args)
    return out


def folder_bytes(folder: pathlib.Path) -> dict:
    """Every file of `folder` (not recursive): name -> bytes."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}

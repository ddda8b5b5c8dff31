"""clothtool.rerun: a recording logged to an .rrd file reads back equal with the Rerun SDK.

The recording is simulated in the test (the built-in corner fold on the napkin), written as
XML, logged by path to an .rrd file, and read back with ``rerun.chunk.RrdReader``; every
per-frame value is compared with what ``clothtool.read`` and ``clothtool.dgli`` return.
``rerun rrd verify`` (the SDK's own CLI) must accept the file too.

Needs: the clothtool package, rerun-sdk (the ``rerun`` extra; also in ``test``).
"""

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest

import clothtool

rr = pytest.importorskip("rerun")
import clothtool.rerun as ctr  # noqa: E402

import pyarrow as pa  # noqa: E402  (a dependency of rerun-sdk)

GRASP_POINTS = ["c0", "c1", "c2", "c3", "m01", "m12", "m23", "m30"]


@pytest.fixture(scope="module")
def fold_xml(tmp_path_factory) -> Path:
    rec = clothtool.simulate(clothtool.Trace.builtin("corner_fold"), scene="napkin")
    path = tmp_path_factory.mktemp("rerun") / "corner_fold.xml"
    clothtool.write(path, rec)
    return path


@pytest.fixture(scope="module")
def rec(fold_xml):
    return clothtool.read(fold_xml)


def frame_labels(rec):
    """A label per frame from the grasp flags: FL before the first grasp, FO_1C after."""
    held = rec.grasped.any(axis=1)
    first = int(np.argmax(held)) if held.any() else len(rec)
    return ["FL" if k < first else ("" if held[k] else "FO_1C") for k in range(len(rec))]


@pytest.fixture(scope="module")
def rrd(fold_xml, rec, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rrd") / "fold.rrd"
    # A small batch so the columns of one entity span several send_columns calls.
    ctr.save(fold_xml, out, dgli=True, labels=frame_labels(rec), batch_frames=16)
    return out


def read_columns(path: Path):
    """{entity: {component: [(frame, value as a Python list), ...]}} plus static components."""
    store = rr.chunk.RrdReader(path).stream().collect()
    temporal, static = {}, {}
    for chunk in store.stream():
        batch = chunk.to_record_batch()
        entity = chunk.entity_path
        names = batch.schema.names
        frames = batch.column("frame").to_pylist() if "frame" in names else None
        for name in names:
            if ":" not in name or name in ("frame", "time") or name.startswith("rerun."):
                continue
            component = name.split(":", 1)[1] if name.startswith(entity + ":") else name
            values = batch.column(name).to_pylist()
            if chunk.is_static:
                static.setdefault(entity, {})[component] = values[-1]
            else:
                rows = temporal.setdefault(entity, {}).setdefault(component, [])
                rows.extend((f, v) for f, v in zip(frames, values) if v is not None)
    for components in temporal.values():
        for rows in components.values():
            rows.sort(key=lambda fv: fv[0])
    return static, temporal


@pytest.fixture(scope="module")
def columns(rrd):
    return read_columns(rrd)


def component(table, entity, name):
    """Component `name` (archetype:field, e.g. 'Mesh3D:vertex_positions') of `entity`."""
    assert entity in table, f"no entity {entity} in {sorted(table)}"
    assert name in table[entity], f"{entity}: components {sorted(table[entity])}, wanted {name}"
    return table[entity][name]


def test_mesh_positions_of_every_frame_equal_the_recording(rec, columns):
    static, temporal = columns
    rows = component(temporal, "/world/cloth", "Mesh3D:vertex_positions")
    assert [f for f, _ in rows] == [int(i) for i in rec.index]
    mid = len(rec) // 2
    np.testing.assert_array_equal(np.asarray(rows[mid][1], dtype=np.float32), rec.positions[mid])
    for k, (_, value) in enumerate(rows):
        assert np.array_equal(np.asarray(value, dtype=np.float32), rec.positions[k]), f"frame {k}"
    # Topology once, static, and both faces drawn.
    triangles = np.asarray(
        component(static, "/world/cloth", "Mesh3D:triangle_indices"), dtype=np.uint32
    )
    np.testing.assert_array_equal(triangles, rec.triangles)
    assert "Mesh3D:triangle_indices" not in temporal["/world/cloth"]
    face = component(static, "/world/cloth", "Mesh3D:face_rendering")
    assert face == [rr.components.MeshFaceRendering.DoubleSided.value]


def test_grasped_particles_are_coloured_by_holder(rec, columns):
    static, temporal = columns
    rows = component(temporal, "/world/cloth", "Mesh3D:vertex_colors")
    points = component(temporal, "/world/grasp_points", "Points3D:colors")
    cloth = component(static, "/world/cloth", "Mesh3D:albedo_factor")[0]
    corner = [int(p) for p in np.ravel(rec.header["grasp_points"][0]["particles"])]
    held = np.flatnonzero(rec.grasped[:, 0] > 0)
    assert held.size and not rec.grasped[-1].any(), "the corner fold holds c0, then lets go"
    for k in range(len(rec)):
        colors = np.asarray(rows[k][1], dtype=np.uint32)
        others = np.setdiff1d(np.arange(rec.particle_count), corner)
        assert (colors[others] == cloth).all(), f"frame {k}: only c0 is ever held"
        if k in held:
            # The holder's colour: the one the grasp point itself has in that frame.
            assert set(colors[corner]) == {points[k][1][0]} and points[k][1][0] != cloth
        else:
            assert (colors[corner] == cloth).all(), f"frame {k}"


def test_controllers_and_triggers_are_there(rec, columns):
    _, temporal = columns
    for c, name in enumerate(["left", "right"]):
        entity = f"/world/controllers/{name}"
        translation = component(temporal, entity, "Transform3D:translation")
        quaternion = component(temporal, entity, "Transform3D:quaternion")
        assert len(translation) == len(quaternion) == len(rec)
        got = np.asarray([v[0] for _, v in translation], dtype=np.float32)
        np.testing.assert_array_equal(got, rec.controller_positions[:, c])
        got_q = np.asarray([v[0] for _, v in quaternion], dtype=np.float32)
        np.testing.assert_array_equal(got_q, rec.controller_orientations[:, c])
    triggers = component(temporal, "/controllers/trigger", "Scalars:scalars")
    np.testing.assert_array_equal(
        np.asarray([v for _, v in triggers], dtype=np.float32), rec.triggers
    )


def test_grasp_points_and_flags_are_there(rec, columns):
    static, temporal = columns
    assert component(static, "/world/grasp_points", "Points3D:labels") == GRASP_POINTS
    positions = component(temporal, "/world/grasp_points", "Points3D:positions")
    got = np.asarray([v for _, v in positions], dtype=np.float32)
    np.testing.assert_array_equal(got, rec.grasp_positions)
    holder = component(temporal, "/grasp/holder", "Scalars:scalars")
    np.testing.assert_array_equal(np.asarray([v for _, v in holder]), rec.grasped.astype(float))
    assert component(static, "/grasp/holder", "SeriesLines:names") == GRASP_POINTS
    any_held = np.asarray(
        [v[0] for _, v in component(temporal, "/grasp/any_held", "Scalars:scalars")]
    )
    np.testing.assert_array_equal(any_held, rec.grasped.any(axis=1).astype(float))
    assert 0 < any_held.sum() < len(rec)


def test_dgli_scalars_match_clothtool_dgli(rec, columns):
    static, temporal = columns
    expected = clothtool.dgli(rec.positions, grid=rec.grid)
    rows = component(temporal, "/dgli", "Scalars:scalars")
    got = np.asarray([v for _, v in rows], dtype=np.float64)
    assert got.shape == expected.shape == (len(rec), 28)
    np.testing.assert_array_equal(got, expected)  # NaN == NaN here; same float64 bits
    names = component(static, "/dgli", "SeriesLines:names")
    assert len(names) == 28 and names[0] == "d_1_0" and names[-1] == "d_7_6"


def test_time_lines_are_seconds_and_frame_index(rec, rrd):
    store = rr.chunk.RrdReader(rrd).stream().collect()
    for chunk in store.stream():
        if chunk.entity_path != "/world/cloth" or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        times = batch.column("time")
        assert pa.types.is_duration(times.type)
        ns = np.asarray(
            times.cast(pa.duration("ns")).to_numpy(zero_copy_only=False), dtype=np.int64
        )
        frames = np.asarray(batch.column("frame").to_pylist())
        np.testing.assert_array_equal(ns, rec.t_ns[frames - int(rec.index[0])].astype(np.int64))


def test_labels_are_logged_on_labelled_frames(rec, columns):
    _, temporal = columns
    expected = [(int(f), v) for f, v in zip(rec.index, frame_labels(rec)) if v]
    rows = component(temporal, "/labels", "TextLog:text")
    assert [(f, v[0] if isinstance(v, list) else v) for f, v in rows] == expected


def test_rerun_cli_verifies_the_file(rrd):
    exe = shutil.which("rerun", path=os.path.dirname(sys.executable)) or shutil.which("rerun")
    if exe is None:
        pytest.skip("the rerun CLI is not on PATH")
    proc = subprocess.run([exe, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_command_line_writes_one_file_for_several_recordings(fold_xml, rec, tmp_path):
    second = tmp_path / "again.xml"
    shutil.copy(fold_xml, second)
    out = tmp_path / "both.rrd"
    proc = subprocess.run(
        [sys.executable, "-m", "clothtool.rerun", str(fold_xml), str(second), "--save", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert out.is_file() and not list(tmp_path.glob(".both.rrd.tmp-*"))
    _, temporal = read_columns(out)
    for prefix in ("/corner_fold", "/again"):
        rows = component(temporal, f"{prefix}/world/cloth", "Mesh3D:vertex_positions")
        np.testing.assert_array_equal(np.asarray(rows[-1][1], dtype=np.float32), rec.positions[-1])


def test_command_line_reports_a_bad_recording(tmp_path):
    bad = tmp_path / "broken.xml"
    bad.write_text("<recording>")
    out = tmp_path / "out.rrd"
    proc = subprocess.run(
        [sys.executable, "-m", "clothtool.rerun", str(bad), "--save", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1
    assert "broken.xml" in proc.stderr
    assert not out.exists() and not list(tmp_path.glob(".out.rrd.tmp-*"))


def test_labels_that_do_not_fit_are_refused(rec, tmp_path):
    with pytest.raises(ValueError, match="entries"):
        ctr.save(rec, tmp_path / "x.rrd", labels=["FL"] * (len(rec) + 1))
    with pytest.raises(ValueError, match="frame 99999"):
        ctr.save(rec, tmp_path / "x.rrd", labels={99999: "FL"})
    assert not (tmp_path / "x.rrd").exists()


def test_labels_csv(tmp_path):
    csv = tmp_path / "labels.csv"
    csv.write_text("recording,frame,interval,label\n0,0,0,FL\n0,1,0,FL\n")
    assert ctr.read_labels(csv) == {0: "FL", 1: "FL"}
    csv.write_text("frame,label\nzero,FL\n")
    with pytest.raises(ValueError, match=r"labels.csv:2: frame 'zero'"):
        ctr.read_labels(csv)
    csv.write_text("frame,label\n3,FL\n3,FO_1C\n")
    with pytest.raises(ValueError, match=r"labels.csv:3: frame 3 is labelled twice \(line 2\)"):
        ctr.read_labels(csv)
    csv.write_text("frame,name\n3,FL\n")
    with pytest.raises(ValueError, match=r"labels.csv:1: .*lacks column\(s\) label"):
        ctr.read_labels(csv)


def test_labels_csv_of_several_recordings_picks_the_one_logged(tmp_path):
    csv = tmp_path / "labels.csv"
    csv.write_text(
        "recording,frame,interval,label\n"
        "runs/a.xml,0,0,FL\nruns/b.xml,0,0,FO_H\nruns/b.xml,1,0,FO_H\n"
    )
    with pytest.raises(ValueError, match="labels of 2 recordings"):
        ctr.read_labels(csv)
    assert ctr.read_labels(csv, recording="/data/runs/b.xml") == {0: "FO_H", 1: "FO_H"}
    assert ctr.read_labels(csv, recording="a.mcap") == {0: "FL"}  # same stem
    with pytest.raises(ValueError, match="no rows for recording c.xml"):
        ctr.read_labels(csv, recording="c.xml")


def test_command_line_logs_labels_from_a_csv(fold_xml, rec, tmp_path):
    csv = tmp_path / "labels.csv"
    rows = [f"{fold_xml},{int(f)},0,{v}" for f, v in zip(rec.index, frame_labels(rec)) if v]
    rows.append(f"other.xml,0,0,FO_H")
    csv.write_text("recording,frame,interval,label\n" + "\n".join(rows) + "\n")
    out = tmp_path / "labelled.rrd"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "clothtool.rerun",
            str(fold_xml),
            "--labels",
            str(csv),
            "--save",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    _, temporal = read_columns(out)
    got = [(f, v[0]) for f, v in component(temporal, "/labels", "TextLog:text")]
    assert got == [(int(f), v) for f, v in zip(rec.index, frame_labels(rec)) if v]


def test_labels_need_one_recording(fold_xml, tmp_path):
    with pytest.raises(ValueError, match="single recording"):
        ctr.save([fold_xml, fold_xml], tmp_path / "x.rrd", labels=["FL"])


def with_header(rec, **changes):
    """A copy of `rec` whose header has `changes`; `frames` keeps that many frames."""
    keep = slice(0, changes.pop("frames", len(rec)))
    header = dict(rec.header, **changes)
    return clothtool.Recording(
        header,
        rec.positions[keep],
        t_ns=rec.t_ns[keep],
        index=rec.index[keep],
        triangles=rec.triangles,
        controller_positions=rec.controller_positions[keep],
        controller_orientations=rec.controller_orientations[keep],
        triggers=rec.triggers[keep],
        buttons=rec.buttons[keep],
        trackpad_axes=rec.trackpad_axes[keep],
        grasp_positions=rec.grasp_positions[keep],
        grasp_orientations=rec.grasp_orientations[keep],
        grasped=rec.grasped[keep],
    )


def test_y_up_recording_gets_y_up_view_and_table(rec, tmp_path):
    yup = with_header(rec, up_axis="y")  # positions unchanged: only the table and view move
    assert yup.header["up_axis"] == "y"
    out = ctr.save(yup, tmp_path / "yup.rrd")
    static, _ = read_columns(out)
    z_up = static_view(ctr, "z")
    y_up = static_view(ctr, "y")
    assert component(static, "/world", "ViewCoordinates:xyz")[0] == y_up != z_up
    half = component(static, "/world/table", "Boxes3D:half_sizes")[0]
    assert half[1] == pytest.approx(0.01) and half[2] > 0.2  # thin along y


def static_view(module, up):
    coords = (
        rr.ViewCoordinates.RIGHT_HAND_Y_UP if up == "y" else rr.ViewCoordinates.RIGHT_HAND_Z_UP
    )
    return coords.as_component_batches()[0].as_arrow_array().to_pylist()[0]


def test_an_empty_recording_logs_its_static_parts(rec, tmp_path):
    out = ctr.save(with_header(rec, frames=0), tmp_path / "empty.rrd", dgli=True)
    static, temporal = read_columns(out)
    np.testing.assert_array_equal(
        np.asarray(component(static, "/world/cloth", "Mesh3D:triangle_indices")), rec.triangles
    )
    assert "/world/cloth" not in temporal


def test_log_without_a_stream_needs_an_active_recording(rec, tmp_path):
    code = (
        "import clothtool, clothtool.rerun as ctr, rerun as rr, sys\n"
        "try:\n"
        "    ctr.log(sys.argv[1])\n"
        "except RuntimeError as err:\n"
        "    print(err)\n"
        "rr.init('clothtool-test', recording_id='active')\n"
        "rr.save(sys.argv[2])\n"
        "ctr.log(sys.argv[1])\n"
        "rr.disconnect()\n"
    )
    path = tmp_path / "rec.xml"
    clothtool.write(path, with_header(rec, frames=5))
    out = tmp_path / "active.rrd"
    proc = subprocess.run(
        [sys.executable, "-c", code, str(path), str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert "no active Rerun recording" in proc.stdout
    _, temporal = read_columns(out)
    assert len(component(temporal, "/world/cloth", "Mesh3D:vertex_positions")) == 5


def test_missing_rerun_sdk_names_the_extra():
    code = (
        "import sys; sys.modules['rerun'] = None\n"
        "try:\n"
        "    import clothtool.rerun\n"
        "except ImportError as err:\n"
        "    print(err)\n"
        "else:\n"
        "    raise SystemExit('imported without rerun')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr + proc.stdout
    assert "pip install .[rerun]" in proc.stdout


def test_nothing_else_in_the_package_imports_rerun():
    code = (
        "import sys, clothtool, clothtool.dask\n"
        "assert 'rerun' not in sys.modules, 'rerun imported'\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_vertex_normals_are_the_area_weighted_sum_of_face_normals(rec, columns):
    _, temporal = columns
    k = len(rec) // 2
    p = rec.positions[k].astype(np.float64)
    expected = np.zeros_like(p)
    for a, b, c in rec.triangles.astype(np.int64):
        n = np.cross(p[b] - p[a], p[c] - p[a])
        expected[[a, b, c]] += n
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    got = ctr.vertex_normals(rec.positions[k : k + 1], rec.triangles)[0]
    # The cross products are float32 (relative error ~1e-7 of each face normal).
    np.testing.assert_allclose(got, expected, atol=1e-5)
    logged = np.asarray(component(temporal, "/world/cloth", "Mesh3D:vertex_normals")[k][1])
    np.testing.assert_array_equal(logged.astype(np.float32), got)
    # The first frame lies flat on the table: every normal is vertical.
    flat = ctr.vertex_normals(rec.positions[:1], rec.triangles)[0]
    np.testing.assert_allclose(np.abs(flat[:, 2]), 1.0, atol=1e-4)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_line(pipe, text: str, timeout: float) -> threading.Thread:
    """Reads `pipe` on a thread (to its end, so the writer never blocks on a full pipe, then
    closes it) until a line contains `text`; fails after `timeout` s. Returns the thread."""
    found = threading.Event()

    def read():
        with pipe:
            for line in pipe:
                if text in line:
                    found.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    if not found.wait(timeout):
        pytest.fail(f"no line with {text!r} from the rerun server within {timeout} s")
    return reader


def test_command_line_streams_to_a_running_viewer(fold_xml, rec, tmp_path):
    """--connect: a Rerun process on loopback (no window; it saves what it receives)."""
    exe = shutil.which("rerun", path=os.path.dirname(sys.executable)) or shutil.which("rerun")
    if exe is None:
        pytest.skip("the rerun CLI is not on PATH")
    port, received = free_port(), tmp_path / "received.rrd"
    server = subprocess.Popen(
        [exe, "--bind", "127.0.0.1", "--port", str(port), "--save", str(received)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    reader = None
    try:
        reader = wait_for_line(server.stderr, "Listening for gRPC connections", timeout=60)
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        proc = subprocess.run(
            [sys.executable, "-m", "clothtool.rerun", str(fold_xml), "--connect", url],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
        if reader is not None:
            reader.join(timeout=10)
        else:
            server.stderr.close()
    with warnings.catch_warnings():
        # A server stopped by SIGINT may leave the file without its footer (index); the
        # stream reader reads it whole either way.
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        _, temporal = read_columns(received)
    rows = component(temporal, "/world/cloth", "Mesh3D:vertex_positions")
    assert len(rows) == len(rec)
    np.testing.assert_array_equal(np.asarray(rows[-1][1], dtype=np.float32), rec.positions[-1])


def test_recordings_whose_stems_clash_keep_their_file_names(rec, tmp_path):
    clothtool.write(tmp_path / "take.xml", rec)
    clothtool.write(tmp_path / "take.mcap", rec)
    out = ctr.save([tmp_path / "take.xml", tmp_path / "take.mcap"], tmp_path / "both.rrd")
    _, temporal = read_columns(out)
    for prefix in ("/take.xml", "/take.mcap"):
        rows = component(temporal, f"{prefix}/world/cloth", "Mesh3D:vertex_positions")
        np.testing.assert_array_equal(np.asarray(rows[0][1], dtype=np.float32), rec.positions[0])


@pytest.mark.parametrize(
    "args, message",
    [
        (["--save", "x.rrd", "--spawn"], "not allowed with argument"),
        (["--labels", "l.csv", "--save", "x.rrd", "SECOND"], "--labels needs exactly one"),
        (["--batch-frames", "0", "--save", "x.rrd"], "--batch-frames must be at least 1"),
    ],
)
def test_command_line_usage_errors_exit_2(fold_xml, tmp_path, args, message):
    second = tmp_path / "second.xml"
    shutil.copy(fold_xml, second)
    argv = [str(second) if a == "SECOND" else a for a in args]
    proc = subprocess.run(
        [sys.executable, "-m", "clothtool.rerun", str(fold_xml), *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert not list(tmp_path.glob("*.rrd"))

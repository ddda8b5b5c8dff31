"""Recordings through Python: read / iter_frames / write, against the CLI's files."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import clothtool

from conftest import run_cli


def test_read_matches_the_cli_info_of_the_same_file(clothtool_bin, demo_xml, demo_rec):
    info = json.loads(run_cli(clothtool_bin, "info", "--json", str(demo_xml)).stdout)[0]
    rec = demo_rec
    assert len(rec) == info["frames"] == rec.positions.shape[0]
    assert rec.particle_count == info["particles"]
    assert list(rec.grid) == info["grid"]
    assert rec.times[-1] - rec.times[0] == pytest.approx(info["duration_s"], abs=1e-9)
    assert rec.header["sample_rate_hz"] == info["sample_rate_hz"]
    assert rec.header["task"]["sequence"] == info["sequence"]
    # Grasp intervals as the CLI segments them: frames where any grasp point is held.
    held = np.flatnonzero((rec.grasped != 0).any(axis=1))
    spans = info["grasp_intervals"]
    assert len(spans) == 1
    assert (held[0], held[-1]) == (spans[0]["start_frame"], spans[0]["end_frame"])
    names = [f"{g['name']}:{'left' if h == 1 else 'right'}"
             for g, h in zip(rec.header["grasp_points"], rec.grasped[held[0]]) if h]
    assert names == spans[0]["points"]


def test_arrays_have_the_documented_dtypes_and_shapes(demo_rec):
    rec = demo_rec
    f, n = rec.positions.shape[:2]
    expected = {
        "index": (np.uint32, (f,)),
        "t_ns": (np.uint64, (f,)),
        "times": (np.float64, (f,)),
        "positions": (np.float32, (f, n, 3)),
        "controller_positions": (np.float32, (f, 2, 3)),
        "controller_orientations": (np.float32, (f, 2, 4)),
        "triggers": (np.float32, (f, 2)),
        "buttons": (np.bool_, (f, 2, 3)),
        "trackpad_axes": (np.float32, (f, 2, 2)),
        "grasp_positions": (np.float32, (f, 8, 3)),
        "grasp_orientations": (np.float32, (f, 8, 4)),
        "grasped": (np.int8, (f, 8)),
        "triangles": (np.uint32, (2 * 19 * 19, 3)),
    }
    for name, (dtype, shape) in expected.items():
        arr = getattr(rec, name)
        assert arr.dtype == dtype, name
        assert arr.shape == shape, name
    assert set(np.unique(rec.grasped)) <= {0, 1, 2}
    np.testing.assert_array_equal(rec.index, np.arange(f))
    np.testing.assert_allclose(rec.times, rec.t_ns * 1e-9, rtol=0, atol=1e-15)


def test_positions_match_the_xml_read_positionally(demo_xml, demo_rec):
    """Issue 2's positional contract: root[2][j][11][0][0][i][0] holds vertex i of frame j,
    and clothtool reads exactly those numbers (float32 of the decimal text)."""
    root = ET.parse(demo_xml).getroot()
    frames = root[2]
    rec = demo_rec
    assert len(frames) == len(rec)
    for j in (0, len(frames) // 2, len(frames) - 1):
        vertices = frames[j][11][0][0]
        assert len(vertices) == rec.particle_count
        for i in range(rec.particle_count):
            attrib = vertices[i][0].attrib
            for axis, key in enumerate("xyz"):
                # The writer prints the shortest decimal that reads back to the float32
                # ("0.0015", not "0.001500000013038516"), so Python's float of the text,
                # rounded to float32, is exactly the value clothtool returns.
                value = rec.positions[j, i, axis]
                assert np.float32(float(attrib[key])) == value, (j, i, key)
                assert float(attrib[key]) == float(str(value)), (j, i, key)


def test_read_arrays_are_zero_copy_views_of_rust_buffers(demo_rec):
    # numpy owns no copy: the data buffer is the Vec that Rust filled.
    for name in ("positions", "times", "grasped"):
        arr = getattr(demo_rec, name)
        assert arr.base is not None, name
        assert not arr.flags.owndata, name
        assert arr.flags.c_contiguous, name
    # The getter hands out the same array every time, not a fresh copy.
    assert demo_rec.positions is demo_rec.positions


def test_iter_frames_streams_the_same_frames_as_read(demo_xml, demo_rec):
    it = clothtool.iter_frames(demo_xml)
    assert it.header == demo_rec.header
    count = 0
    for j, frame in enumerate(it):
        assert frame.index == demo_rec.index[j]
        assert frame.t_ns == demo_rec.t_ns[j]
        assert frame.time == demo_rec.times[j]
        np.testing.assert_array_equal(frame.positions, demo_rec.positions[j])
        np.testing.assert_array_equal(frame.grasped, demo_rec.grasped[j])
        np.testing.assert_array_equal(frame.buttons, demo_rec.buttons[j])
        np.testing.assert_array_equal(frame.controller_orientations,
                                      demo_rec.controller_orientations[j])
        count += 1
    assert count == len(demo_rec)


def test_write_then_read_round_trips_every_array(tmp_path, demo_rec):
    out = tmp_path / "copy.xml"
    clothtool.write(out, demo_rec)
    back = clothtool.read(out)
    assert back.header == demo_rec.header
    for name in ("index", "t_ns", "positions", "controller_positions",
                 "controller_orientations", "triggers", "buttons", "trackpad_axes",
                 "grasp_positions", "grasp_orientations", "grasped", "triangles"):
        np.testing.assert_array_equal(getattr(back, name), getattr(demo_rec, name), name)


def test_a_recording_built_from_arrays_is_written_and_validated_by_the_cli(
    tmp_path, clothtool_bin, demo_rec
):
    f = 5
    positions = np.repeat(demo_rec.positions[:1], f, axis=0).astype(np.float64)
    positions[:, :, 2] += np.linspace(0, 0.01, f)[:, None]
    grasped = np.zeros((f, 8), dtype=np.int8)
    grasped[1:4, 0] = 2
    rec = clothtool.Recording(demo_rec.header, positions, times=np.arange(f) * 0.1,
                              triangles=demo_rec.triangles, grasped=grasped)
    assert rec.positions.dtype == np.float32 and rec.positions.shape == (f, 400, 3)
    assert len(rec) == f
    path = tmp_path / "built.xml"
    clothtool.write(path, rec)
    run_cli(clothtool_bin, "validate", str(path))
    back = clothtool.read(path)
    np.testing.assert_array_equal(back.positions, positions.astype(np.float32))
    np.testing.assert_array_equal(back.grasped, grasped)
    np.testing.assert_array_equal(back.t_ns, np.arange(f, dtype=np.uint64) * 100_000_000)


def test_mcap_write_then_read_and_stream(tmp_path, demo_rec):
    path = tmp_path / "copy.mcap"
    clothtool.write(path, demo_rec)
    back = clothtool.read(path)
    np.testing.assert_array_equal(back.positions, demo_rec.positions)
    np.testing.assert_array_equal(back.grasped, demo_rec.grasped)
    frames = list(clothtool.iter_frames(path))
    assert len(frames) == len(demo_rec)
    np.testing.assert_array_equal(frames[-1].positions, demo_rec.positions[-1])


def test_the_cli_demo_mcap_reads_like_its_xml(demo_dir, demo_rec):
    mcap = demo_dir / "corner_fold.mcap"
    if not mcap.exists():
        pytest.fail("clothtool demo no longer writes corner_fold.mcap next to the XML")
    rec = clothtool.read(mcap)
    assert rec.header["cloth"] == demo_rec.header["cloth"]
    for name in ("t_ns", "positions", "grasped", "controller_positions", "triggers"):
        np.testing.assert_array_equal(getattr(rec, name), getattr(demo_rec, name), name)


def test_graph_sequences_lists_the_shipped_graph(tmp_path):
    seqs = clothtool.graph_sequences()
    assert len(seqs) == 19
    assert {"code": "2PM_2PCM", "codes": ["2PM", "2PCM"], "grasps": ["PP_mm", "PP_cm"],
            "path": ["FL", "FO_H", "FO_H2"]} in seqs
    bad = tmp_path / "graph.json"
    bad.write_text('{"start": "FL", "terminals": ["FO_X"], "edges": []}')
    with pytest.raises(clothtool.DatasetError, match=r"graph.json: terminals\[0\]: unknown label `FO_X`"):
        clothtool.graph_sequences(graph=bad)

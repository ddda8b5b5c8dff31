"""Traces and simulated episodes."""

import numpy as np
import pytest

import clothtool

from conftest import run_cli


def test_builtin_trace_round_trips_through_a_file(tmp_path):
    trace = clothtool.Trace.builtin("corner_fold")
    assert len(trace) > 10 and trace.duration > 3
    assert trace.positions.shape == (len(trace), 2, 3) and trace.positions.dtype == np.float32
    assert trace.triggers.max() > 0.5  # the fold closes a trigger
    path = tmp_path / "t.jsonl"
    trace.write(path)
    back = clothtool.Trace.read(path)
    for name in ("times", "positions", "orientations", "triggers", "buttons", "line_pinch"):
        np.testing.assert_array_equal(getattr(back, name), getattr(trace, name), name)
    again = clothtool.Trace.from_arrays(
        trace.times, trace.positions, orientations=trace.orientations,
        triggers=trace.triggers, buttons=trace.buttons, line_pinch=trace.line_pinch,
    )
    np.testing.assert_array_equal(again.positions, trace.positions)


def test_simulate_equals_the_cli_episode(tmp_path, clothtool_bin):
    out = tmp_path / "cli.xml"
    run_cli(clothtool_bin, "simulate", "--builtin", "corner-fold", "--out", str(out))
    cli = clothtool.read(out)
    py = clothtool.simulate("corner_fold")
    assert len(py) == len(cli) > 10
    np.testing.assert_array_equal(py.positions, cli.positions)
    np.testing.assert_array_equal(py.grasped, cli.grasped)
    assert (py.grasped != 0).any()
    # Deterministic: the same call twice is bit-identical.
    np.testing.assert_array_equal(clothtool.simulate("corner_fold").positions, py.positions)


def test_simulate_with_a_trace_object_and_seed():
    trace = clothtool.Trace.builtin("corner_fold", seed=3)
    a = clothtool.simulate(trace, seed=3, duration=1.0)
    b = clothtool.simulate(trace, seed=4, duration=1.0)
    assert a.positions.shape == (11, 400, 3)
    assert not np.array_equal(a.positions[0], b.positions[0])  # placement differs by seed
    assert a.header["task"]["seed"] == 3


def test_trace_errors():
    with pytest.raises(clothtool.TraceError, match="time"):
        clothtool.Trace.from_arrays([0.0, 0.0], np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match=r"\(S, 2, 3\)"):
        clothtool.Trace.from_arrays([0.0, 1.0], np.zeros((2, 3)))
    with pytest.raises(clothtool.TraceError, match="nope.jsonl"):
        clothtool.Trace.read("nope.jsonl")
    with pytest.raises(clothtool.SimError, match="nope.toml"):
        clothtool.simulate(None, scene="nope.toml")
    with pytest.raises(ValueError, match="corner_fold"):
        clothtool.Trace.builtin("spin")


"""dGLI bindings: values against the Rust CLI, a pure numpy reference and the spec."""

import numpy as np
import pytest

import clothtool
import reference

from conftest import run_cli


def flat_square(n=20, side=0.5):
    h = side / (n - 1)
    p = np.arange(n * n)
    return np.stack([(p % n) * h, (p // n) * h, np.zeros(n * n)], axis=1)


def test_same_corner_pair_of_a_flat_square_matches_the_spec():
    v = clothtool.dgli(flat_square(), grid=(20, 20))
    assert v.shape == (28,) and v.dtype == np.float64
    k = [tuple(p) for p in clothtool.pairs()].index((7, 0))
    assert v[k] == pytest.approx(6.540615135 / 0.5, abs=1e-5)  # spec §5.1
    a = clothtool.dgli(flat_square(), grid=(20, 20), method="analytic")
    assert a[k] == pytest.approx(6.540615135 / 0.5, abs=1e-8)


def test_batch_equals_single_frames_for_float32_and_float64(demo_rec):
    batch32 = clothtool.dgli(demo_rec.positions, grid=demo_rec.grid)
    assert batch32.shape == (len(demo_rec), 28)
    batch64 = clothtool.dgli(demo_rec.positions.astype(np.float64), grid=demo_rec.grid)
    # float32 -> float64 is exact, so both inputs give the same numbers.
    np.testing.assert_array_equal(batch32, batch64)
    for j in (0, len(demo_rec) // 2, len(demo_rec) - 1):
        np.testing.assert_array_equal(
            clothtool.dgli(demo_rec.positions[j], grid=(20, 20)), batch32[j]
        )
    # Non-contiguous input is accepted and gives the same values.
    strided = np.asarray(demo_rec.positions, dtype=np.float64)[::2]
    np.testing.assert_array_equal(clothtool.dgli(strided, grid=(20, 20)), batch32[::2])
    # Lists are read as float64.
    np.testing.assert_array_equal(
        clothtool.dgli(demo_rec.positions[3].tolist(), grid=(20, 20)), batch32[3]
    )


def test_values_match_a_pure_numpy_reference(demo_rec):
    segs = clothtool.segments((20, 20), 1).astype(np.int64)
    ours = clothtool.dgli(demo_rec.positions, grid=(20, 20))
    ref = reference.dgli_fd(demo_rec.positions, segs)
    finite = np.isfinite(ref)
    assert finite.sum() > 0.5 * ref.size
    err = np.abs(ours[finite] - ref[finite])
    # The reference's arcsin form loses precision where a dot product nears ±1 (about
    # sqrt(2 ulp) = 1.5e-8 rad per term, a few terms per Ω), which the ε = 1e-5 m
    # difference magnifies to a few 1e-3 /m. The demo's folded napkin lies flat, two
    # layers 3 mm apart, so many pairs sit near that regime: the median difference is
    # ~1.2e-8 /m (values are O(1-10) /m, so a relative 1e-9).
    assert err.max() < 5e-3
    assert np.median(err) < 5e-8


def test_geometry_helpers_match_the_reference():
    np.testing.assert_array_equal(clothtool.border((20, 30)), reference.border(20, 30))
    assert clothtool.border((20, 20)).dtype == np.uint32
    assert clothtool.segments((20, 20)).shape == (8, 2)
    assert [tuple(p) for p in clothtool.pairs()] == reference.pairs()
    rng = np.random.default_rng(1)
    a, b, c, d = rng.normal(size=(4, 3))
    assert clothtool.gli(a, b, c, d) == pytest.approx(reference.gli(a, b, c, d), abs=1e-12)
    assert clothtool.gli(a, b, c, d, normalized=True) == pytest.approx(
        reference.gli(a, b, c, d) / (4 * np.pi), abs=1e-12
    )


def test_methods_and_normalisation(demo_rec):
    p = demo_rec.positions[40]
    fd = clothtool.dgli(p, grid=(20, 20))
    an = clothtool.dgli(p, grid=(20, 20), method="analytic")
    np.testing.assert_allclose(fd, an, atol=1e-3)
    np.testing.assert_allclose(
        clothtool.dgli(p, grid=(20, 20), normalized=True), fd / (4 * np.pi), rtol=1e-15
    )
    legacy = clothtool.dgli(p, grid=(20, 20), method="legacy")
    assert legacy.shape == (28,) and np.isfinite(legacy).all()


def test_representations(demo_rec):
    p = demo_rec.positions
    nb = clothtool.normalized_border(p, (20, 20))
    border = reference.border(20, 20)
    assert nb.shape == (len(demo_rec), 3 * len(border))
    expected = (p[:, border].astype(np.float64) - p[:, border[:1]]).reshape(len(demo_rec), -1)
    np.testing.assert_array_equal(nb, expected)
    img = clothtool.border_image(p, (20, 20), size=32)
    assert img.shape == (len(demo_rec), 32, 32) and img.dtype == np.uint8
    assert set(np.unique(img)) == {0, 1}
    np.testing.assert_array_equal(clothtool.border_image(p[0], (20, 20), size=32), img[0])


def test_extract_dgli_equals_the_cli_npy(tmp_path, clothtool_bin, demo_dir, demo_rec):
    out = tmp_path / "x.npy"
    run_cli(clothtool_bin, "extract-dgli", str(demo_dir), "-o", str(out))
    cli = np.load(out)
    py = clothtool.extract_dgli([demo_dir])
    assert py["files"] == clothtool.collect_recordings([demo_dir])
    # The demo's XML and MCAP copies are one recording, read once from the MCAP (issue 17).
    assert py["files"] == [str(demo_dir / "corner_fold.mcap")]
    assert cli.shape == (len(py["frame"]), 4 + 28)
    np.testing.assert_array_equal(cli[:, 0], py["recording"])
    np.testing.assert_array_equal(cli[:, 1], py["frame"])
    np.testing.assert_array_equal(cli[:, 2], py["time"])
    np.testing.assert_array_equal(cli[:, 3], py["grasp_state"])
    np.testing.assert_array_equal(cli[:, 4:], py["features"])
    # And the same numbers as the per-array API on the XML copy's frames.
    np.testing.assert_array_equal(py["features"], clothtool.dgli(demo_rec.positions, (20, 20)))
    assert len(py["columns"]) == 28 and py["columns"][0].startswith("d_")


def test_extract_dgli_features_are_zero_copy_and_thread_independent(demo_xml, tmp_path):
    copy = tmp_path / "copy.xml"
    copy.write_bytes(demo_xml.read_bytes())
    one = clothtool.extract_dgli(demo_xml, threads=1)
    two = clothtool.extract_dgli([demo_xml, copy], threads=2)
    f = one["features"]
    assert f.dtype == np.float64 and f.flags.c_contiguous
    assert f.base is not None and not f.flags.owndata
    assert one["recording"].dtype == np.uint32 and one["grasp_state"].dtype == np.int8
    np.testing.assert_array_equal(two["features"][: len(f)], f)
    np.testing.assert_array_equal(two["features"][len(f):], f)
    np.testing.assert_array_equal(two["recording"], np.repeat([0, 1], len(f)))
    for repr_, width in (("normalized_border", 3 * 76), ("image", 16 * 16)):
        t = clothtool.extract_dgli(demo_xml, repr=repr_, image_size=16)
        assert t["features"].shape == (len(f), width)

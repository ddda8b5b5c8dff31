"""The exception tree and the argument checks."""

import numpy as np
import pytest

import clothtool


def test_exception_tree():
    for cls in (clothtool.DatasetError, clothtool.DgliError, clothtool.FeatureError):
        assert issubclass(cls, clothtool.ClothtoolError)
        assert cls.__module__ == "clothtool"
    assert issubclass(clothtool.ClothtoolError, Exception)


def test_missing_file_raises_a_dataset_error_naming_it(tmp_path):
    missing = tmp_path / "nope.xml"
    with pytest.raises(clothtool.DatasetError, match="nope.xml"):
        clothtool.read(missing)
    with pytest.raises(clothtool.ClothtoolError, match="nope.xml"):
        clothtool.iter_frames(missing)


def test_malformed_xml_names_the_file_and_line(tmp_path, demo_xml):
    text = demo_xml.read_text()
    cut = tmp_path / "cut.xml"
    # Break one vertex's number in the middle of the file.
    i = text.index('x="', len(text) // 2)
    cut.write_text(text[:i] + 'x="abc"' + text[i + len('x="'):])
    with pytest.raises(clothtool.DatasetError, match=r"cut\.xml:\d+:\d+"):
        clothtool.read(cut)
    frames = clothtool.iter_frames(cut)
    with pytest.raises(clothtool.DatasetError, match="frame"):
        for _ in frames:
            pass


def test_unknown_extension_is_a_dataset_error(tmp_path, demo_rec):
    with pytest.raises(clothtool.DatasetError, match="unknown recording format"):
        clothtool.write(tmp_path / "x.txt", demo_rec)
    assert not (tmp_path / "x.txt").exists()


def test_wrong_shapes_raise_value_error_naming_the_expected_shape():
    with pytest.raises(ValueError, match=r"\(N, 3\) or \(F, N, 3\) with N = 400.*\(10, 3\)"):
        clothtool.dgli(np.zeros((10, 3)), grid=(20, 20))
    with pytest.raises(ValueError, match=r"\(N, 3\) or \(F, N, 3\)"):
        clothtool.dgli(np.zeros((2, 400, 2)), grid=(20, 20))
    with pytest.raises(ValueError, match="not a square grid"):
        clothtool.dgli(np.zeros((10, 3)))
    with pytest.raises(ValueError, match=r"\(F, N, 3\)"):
        clothtool.Recording({}, np.zeros((400, 3)))


def test_wrong_dtypes_raise_type_error():
    with pytest.raises(TypeError, match="float32 or float64.*int64"):
        clothtool.dgli(np.zeros((400, 3), dtype=np.int64), grid=(20, 20))
    with pytest.raises(TypeError, match="float32 or float64"):
        clothtool.normalized_border(np.zeros((400, 3), dtype=np.float16), (20, 20))


def test_bad_options_raise_value_error():
    p = np.zeros((400, 3))
    with pytest.raises(ValueError, match="method"):
        clothtool.dgli(p, grid=(20, 20), method="spline")
    with pytest.raises(ValueError, match="eps"):
        clothtool.dgli(p, grid=(20, 20), eps=-1.0)
    with pytest.raises(ValueError, match="repr"):
        clothtool.extract_dgli([], repr="pixels")


def test_dgli_errors_are_dgli_errors():
    with pytest.raises(clothtool.DgliError, match="grid of 1 x 5"):
        clothtool.border((1, 5))
    with pytest.raises(clothtool.DgliError, match="offset 3"):
        clothtool.dgli(np.zeros((16, 3)), grid=(4, 4), offset=3)


def test_extract_failures_raise_or_are_listed(tmp_path, demo_xml):
    bad = tmp_path / "bad.xml"
    bad.write_text("<not a recording")
    with pytest.raises(clothtool.FeatureError, match="bad.xml"):
        clothtool.extract_dgli([demo_xml, bad])
    out = clothtool.extract_dgli([demo_xml, bad], errors="skip")
    assert [f for f, _ in out["failures"]] == [str(bad)]
    assert out["files"] == [str(demo_xml), str(bad)]
    assert set(out["recording"].tolist()) == {0}

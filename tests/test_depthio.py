import cv2
import numpy as np
import pytest

from semsynth.errors import InputError
from semsynth.io.depthio import load_depth
from semsynth.perception.camera import Camera

CAM = Camera.preset("kinect1")


def _png(path, img):
    assert cv2.imwrite(str(path), img)
    return path


def test_png_millimetres_become_metres_with_nan_holes(tmp_path):
    img = np.full((480, 640), 1500, np.uint16)
    img[0, 0] = 0
    d = load_depth(_png(tmp_path / "d.png", img), CAM)
    assert d.dtype == np.float32 and d[1, 1] == pytest.approx(1.5) and np.isnan(d[0, 0])


def test_npy_metres(tmp_path):
    arr = np.full((480, 640), 2.25, np.float32)
    arr[5, 5] = 0
    np.save(tmp_path / "d.npy", arr)
    d = load_depth(tmp_path / "d.npy", CAM)
    assert d[0, 0] == pytest.approx(2.25) and np.isnan(d[5, 5])


def test_real_frame_loads(real_depth_path):
    d = load_depth(real_depth_path, CAM)
    assert 0.15 < np.isnan(d).mean() < 0.3  # its README: about 21 % without a reading


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda p: p, "file not found"),
        (lambda p: (p.write_text("hello"), p)[1], "not an image"),
        (lambda p: _png(p, np.full((480, 640), 100, np.uint8)), "16-bit"),
        (lambda p: _png(p, np.full((480, 640, 3), 100, np.uint8)), "one channel"),
        (lambda p: _png(p, np.full((240, 320), 1000, np.uint16)), "320 x 240"),
        (lambda p: _png(p, np.zeros((480, 640), np.uint16)), "no valid reading"),
    ],
)
def test_bad_png_inputs(tmp_path, make, match):
    path = make(tmp_path / "x.png")
    with pytest.raises(InputError, match=match) as info:
        load_depth(path, CAM)
    assert "x.png" in str(info.value)


@pytest.mark.parametrize(
    "value, match", [(np.nan, "NaN"), (np.inf, "inf"), (-1.0, "negative"), (500.0, "metres")]
)
def test_bad_npy_values(tmp_path, value, match):
    arr = np.full((480, 640), 2.0, np.float32)
    arr[10, 10] = value
    np.save(tmp_path / "x.npy", arr)
    with pytest.raises(InputError, match=match):
        load_depth(tmp_path / "x.npy", CAM)


def test_npy_wrong_rank_and_corrupt(tmp_path):
    np.save(tmp_path / "a.npy", np.ones((4, 4, 4)))
    with pytest.raises(InputError, match="2-D"):
        load_depth(tmp_path / "a.npy")
    (tmp_path / "b.npy").write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(InputError, match="not a readable"):
        load_depth(tmp_path / "b.npy")


@pytest.mark.parametrize(
    "value, match",
    [(np.inf, "inf"), (-np.inf, "inf"), (-1.0, "negative"), (500.0, "metres")],
)
def test_bad_array_values_among_nan(value, match):
    # the array checks read one NaN-skipping least and largest value: a bad value among
    # missing readings (NaN) is still refused, with the same message
    arr = np.full((48, 64), np.nan, np.float32)
    arr[5, 5] = 2.0
    arr[10, 10] = value
    with pytest.raises(InputError, match=match):
        load_depth(arr)


@pytest.mark.parametrize("arr", [np.full((4, 4), np.nan), np.zeros((4, 4)), np.zeros((0, 4))])
def test_array_without_reading(arr):
    with pytest.raises(InputError, match="no valid reading"):
        load_depth(arr)


def test_array_zero_and_nan_are_no_reading():
    arr = np.array([[0.0, np.nan, 1.5]])
    out = load_depth(arr)
    assert out.dtype == np.float32 and np.isnan(out[0, :2]).all() and out[0, 2] == np.float32(1.5)

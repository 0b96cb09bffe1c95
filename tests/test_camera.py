import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from semsynth.errors import InputError
from semsynth.perception.camera import Camera, Pose, resolve_camera


def test_kinect_preset_matches_the_real_frame_intrinsics():
    cam = Camera.preset("kinect1")
    assert (cam.width, cam.height) == (640, 480)
    assert cam.fx == pytest.approx(582.624, abs=1e-3) and cam.cy == pytest.approx(238.444, abs=1e-3)
    assert 55 < cam.hfov_deg < 60  # the maker's 57 degrees


def test_backproject_then_project_is_identity():
    cam = Camera.preset("kinect1")
    depth = np.full((480, 640), 2.0, dtype=np.float32)
    pts = cam.backproject(depth)
    uv = cam.project(pts.reshape(-1, 3))
    u, v = np.meshgrid(np.arange(640), np.arange(480))
    assert np.allclose(uv[:, 0], u.ravel(), atol=1e-3) and np.allclose(uv[:, 1], v.ravel(), atol=1e-3)


def test_backproject_is_the_float32_ray_products():
    # the planes interleaved by cv2.merge: the same numbers as depth times the float32 ray
    # slopes, written channel by channel; NaN stays NaN, a strided depth view is read too
    cam = Camera.preset("kinect1")
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.5, 4.0, (480, 640)).astype(np.float32)
    depth[rng.random((480, 640)) < 0.1] = np.nan
    u = (np.arange(640, dtype=np.float32) - np.float32(cam.cx)) / np.float32(cam.fx)
    v = (np.arange(480, dtype=np.float32) - np.float32(cam.cy)) / np.float32(cam.fy)
    want = np.empty((480, 640, 3), np.float32)
    want[..., 0], want[..., 1], want[..., 2] = depth * u[None, :], depth * v[:, None], depth
    got = cam.backproject(depth)
    assert got.dtype == np.float32 and got.flags.c_contiguous
    np.testing.assert_array_equal(got, want)
    big = np.repeat(np.repeat(depth, 2, axis=0), 2, axis=1)
    np.testing.assert_array_equal(cam.backproject(big[::2, ::2]), want)


def test_to_ground_is_the_rotation_and_height_in_float32():
    # one cv2.transform pass: the float64 rotation and shift to within float32 rounding,
    # NaN kept, any (..., 3) shape, an empty cloud empty
    pose = Pose(1.3, 17.0, -4.0)
    rng = np.random.default_rng(5)
    pts = rng.uniform(-3, 4, (48, 64, 3)).astype(np.float32)
    pts[rng.random((48, 64)) < 0.1] = np.nan
    got = pose.to_ground(pts)
    want = pts.astype(np.float64) @ pose.rotation().T + [0.0, 1.3, 0.0]
    assert got.dtype == np.float32 and got.shape == pts.shape
    np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
    np.testing.assert_allclose(got, want, atol=2e-6)
    # (one point takes cv2's scalar path, a cloud its vector one: the same to float32 rounding)
    np.testing.assert_allclose(pose.to_ground(pts[3, 4]), got[3, 4], atol=1e-6)
    assert pose.to_ground(np.zeros((0, 3))).shape == (0, 3)


@settings(max_examples=40, deadline=None)
@given(h=st.floats(0.3, 2.5), pitch=st.floats(-10, 60), roll=st.floats(-15, 15))
def test_pose_round_trips_through_the_floor_plane(h, pitch, roll):
    pose = Pose(h, pitch, roll)
    back = Pose.from_floor_plane(pose.floor_plane_cam())
    assert back.height_m == pytest.approx(h, abs=1e-9)
    assert back.pitch_deg == pytest.approx(pitch, abs=1e-6)
    assert back.roll_deg == pytest.approx(roll, abs=1e-6)
    floor_pt = np.array([[0.4, 0.0, 2.5]])
    assert np.allclose(pose.to_ground(pose.to_camera(floor_pt)), floor_pt, atol=1e-5)


def test_pitch_down_points_the_optical_axis_at_the_floor():
    fwd = Pose(1.0, 30.0, 0.0).rotation() @ [0, 0, 1]
    assert fwd[1] == pytest.approx(-math.sin(math.radians(30)))


def test_camera_yaml_and_errors(tmp_path):
    good = tmp_path / "cam.yaml"
    good.write_text("fx: 500\nfy: 500\ncx: 160\ncy: 120\nwidth: 320\nheight: 240\n")
    assert resolve_camera(good).width == 320
    bad = tmp_path / "bad.yaml"
    bad.write_text("fx: [unclosed\n")
    with pytest.raises(InputError, match="bad.yaml"):
        resolve_camera(bad)
    partial = tmp_path / "partial.yaml"
    partial.write_text("fx: 500\n")
    with pytest.raises(InputError, match="lacks"):
        resolve_camera(partial)
    with pytest.raises(InputError, match="unknown camera preset"):
        resolve_camera("kinect9")
    with pytest.raises(InputError, match="positive"):
        Camera(fx=-1, fy=1, cx=0, cy=0, width=10, height=10)

"""Ground detection against semsynth.sim ground truth, plus edge cases and random input."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from semsynth.errors import InputError
from semsynth.perception import ground
from semsynth.perception.camera import Camera, Pose
from semsynth.sim import PlacedMesh, SceneSpec, make_scene, render
from semsynth.sim import primitives as prim

CAM = Camera.preset("kinect1")
# level, pitched, steeply pitched and rolled: the range the brief asks for
POSES = [Pose(0.9, 0.0, 0.0), Pose(1.2, 20.0, 5.0), Pose(1.5, 45.0, 10.0), Pose(1.3, 30.0, -10.0)]


@functools.cache
def frame(kind: str, seed: int, pose: Pose, noise: bool):
    return render(make_scene(seed, kind=kind), CAM, pose, noise=noise, seed=seed)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def ground_iou(fr, res) -> float:
    # the stage sees only readings inside the pass-through range (paper: 0.8-4.0 m)
    return iou(res.mask, fr.ground_mask & res.in_range)


@pytest.mark.parametrize("pose", POSES, ids=lambda p: f"p{p.pitch_deg:g}r{p.roll_deg:g}")
@pytest.mark.parametrize("noise", [False, True], ids=["exact", "noisy"])
@pytest.mark.parametrize("seed", [0, 1])
def test_dcgd_ground_mask_and_pose_on_sim_rooms(pose, noise, seed):
    fr = frame("room", seed, pose, noise)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM)
    assert res.found and res.estimated and res.method == "dcgd"
    assert ground_iou(fr, res) >= 0.9
    est = res.pose
    assert abs(est.height_m - pose.height_m) < 0.02
    assert abs(est.pitch_deg - pose.pitch_deg) < 1.0
    assert abs(est.roll_deg - pose.roll_deg) < 1.0
    # the plane is the pose's plane, unit normal pointing up (camera above it)
    assert np.isclose(np.linalg.norm(res.plane[:3]), 1.0) and res.plane[3] > 0
    assert not (res.mask & res.hole_mask).any()


@pytest.mark.parametrize("pose", POSES[1:], ids=lambda p: f"p{p.pitch_deg:g}")
def test_ransac_baseline_on_pitched_rooms(pose):
    fr = frame("room", 0, pose, True)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM, method="ransac")
    assert res.found and res.method == "ransac"
    assert ground_iou(fr, res) >= 0.9
    assert abs(res.pose.height_m - pose.height_m) < 0.03


def test_known_pose_is_used_as_given():
    pose = POSES[1]
    fr = frame("room", 1, pose, True)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM, pose=pose)
    assert res.found and not res.estimated and res.pose == pose
    assert np.allclose(res.plane, pose.floor_plane_cam())
    assert ground_iou(fr, res) >= 0.9
    # a wrong IMU height moves every floor pixel off the plane: no ground, a warning
    wrong = Pose(pose.height_m + 0.5, pose.pitch_deg, pose.roll_deg)
    bad = ground.detect_ground(CAM.backproject(fr.depth), CAM, pose=wrong)
    assert not bad.found and bad.mask.sum() < 1500 and bad.warnings


@pytest.mark.parametrize("pose", POSES[1:], ids=lambda p: f"p{p.pitch_deg:g}")
def test_known_pitch_and_roll_unknown_height(pose):
    fr = frame("room", 0, pose, True)
    imu = Pose(float("nan"), pose.pitch_deg, pose.roll_deg)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM, pose=imu)
    assert res.found and res.estimated
    assert (res.pose.pitch_deg, res.pose.roll_deg) == (pose.pitch_deg, pose.roll_deg)
    assert abs(res.pose.height_m - pose.height_m) < 0.02
    assert ground_iou(fr, res) >= 0.9
    wall = frame("no_ground", 0, pose, True)
    assert not ground.detect_ground(CAM.backproject(wall.depth), CAM, pose=imu).found


@pytest.mark.parametrize("pose", [POSES[0], POSES[2]], ids=["level", "pitched"])
def test_no_ground_scene_reports_not_found(pose):
    fr = frame("no_ground", 0, pose, True)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM)
    assert not res.found and res.pose is None and res.plane is None
    assert not res.mask.any() and not res.hole_mask.any()
    assert any("no ground" in w for w in res.warnings)


@pytest.mark.parametrize("kind", ["hole", "stairs_down"])
@pytest.mark.parametrize("pose", POSES[1:3], ids=lambda p: f"p{p.pitch_deg:g}")
def test_drop_off_is_reported_as_holes(kind, pose):
    fr = frame(kind, 0, pose, True)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM)
    assert res.found and abs(res.pose.height_m - pose.height_m) < 0.02
    y = fr.points_ground[..., 1]
    with np.errstate(invalid="ignore"):
        deep = fr.hole_mask & res.in_range & (y < -0.15)  # deeper than a stair riser
    assert deep.sum() > 500
    # nearly every deep pixel is a hole, and nearly every reported hole is one
    assert (res.hole_mask & deep).sum() / deep.sum() >= 0.9
    assert (res.hole_mask & fr.hole_mask).sum() / res.hole_mask.sum() >= 0.95
    assert ground_iou(fr, res) >= 0.9


def built_scene(floor, objects=()):
    return SceneSpec(objects=[PlacedMesh(m, k) for m, k in objects], floor=floor)


@pytest.mark.parametrize("depth_m", [0.3, 0.8])
def test_level_camera_over_a_pit_keeps_the_upper_floor(depth_m):
    # a level camera at 0.9 m sees the floor only beyond ~2.2 m, where a 2 x 1.3 m pit
    # opens: its bottom is a large plane too. Measured here: with below_weight 1 the
    # 0.3 m deep pit's bottom was taken for the floor (see RansacParams/_CommonParams).
    hole = (-1.0, 1.0, 2.2, 3.5)
    scene = built_scene(prim.floor_with_hole((-6, 6, -1, 10), hole) + prim.pit(hole, depth_m))
    fr = render(scene, CAM, POSES[0], noise=True, seed=1)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM)
    assert abs(res.pose.height_m - 0.9) < 0.02
    with np.errstate(invalid="ignore"):
        deep = fr.hole_mask & res.in_range & (fr.points_ground[..., 1] < -0.15)
    assert deep.sum() > 5000
    assert (res.hole_mask & deep).sum() >= 0.9 * deep.sum()
    assert ground_iou(fr, res) >= 0.9


@pytest.mark.parametrize("method", ["dcgd", "ransac"])
def test_floor_found_below_a_larger_horizontal_surface(method):
    # a bathtub fills the lower image of a level camera: its bottom is the largest
    # horizontal plane (implied camera height 0.33 m) and the floor shows only in the
    # bottom corners (~5,600 pixels)
    fr = frame("furniture", 3, POSES[0], True)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM, method=method)
    assert res.found and abs(res.pose.height_m - 0.9) < 0.03
    assert ground_iou(fr, res) >= 0.9


def test_dcgd_candidates_are_mostly_floor_and_convex_removal_helps():
    fr = frame("room", 1, POSES[1], False)
    pts = CAM.backproject(fr.depth)
    p = ground.DCGDParams()
    valid = ground._in_range(pts[..., 2], p)[::2, ::2]
    gt = fr.ground_mask[::2, ::2]
    cand = ground.dcgd_candidates(pts[::2, ::2], valid, p)
    raw = ground.dcgd_candidates(pts[::2, ::2], valid, ground.DCGDParams(rounds=0))
    precision = (cand & gt).sum() / cand.sum()
    # measured here: 0.87 with the convex removal, 0.80 without (what stays are object
    # parts in cuts where no floor pixel fell, which the plane fit's RANSAC drops)
    assert cand.sum() > 1000 and precision >= 0.85
    assert precision >= (raw & gt).sum() / raw.sum() + 0.05
    # with no readings there are no candidates
    assert not ground.dcgd_candidates(pts[::2, ::2], np.zeros_like(valid), p).any()


def test_empty_and_out_of_range_frames():
    nan = np.full((CAM.height, CAM.width), np.nan, dtype=np.float32)
    res = ground.detect_ground(CAM.backproject(nan), CAM)
    assert not res.found and res.mask.shape == (CAM.height, CAM.width) and res.warnings
    far = np.full((CAM.height, CAM.width), 6.0, dtype=np.float32)  # beyond the 4 m pass-through
    assert not ground.detect_ground(CAM.backproject(far), CAM, method="ransac").found


def test_bad_arguments_raise_input_error():
    pts = CAM.backproject(np.ones((CAM.height, CAM.width), dtype=np.float32))
    with pytest.raises(InputError):
        ground.detect_ground(pts, CAM, method="hough")
    with pytest.raises(InputError):
        ground.detect_ground(pts[:100], CAM)
    with pytest.raises(InputError):
        ground.detect_ground(pts[..., :2], CAM)
    with pytest.raises(InputError):  # a depth image of another size than the points
        ground.detect_ground(pts, CAM, depth=np.ones((10, 10), dtype=np.float32))


@pytest.mark.parametrize("pose", [None, Pose(1.2, 20.0, 5.0), Pose(math.nan, 20.0, 5.0), Pose(1.2, math.nan, math.nan)],
                         ids=["estimated", "given", "no-height", "no-tilt"])
def test_the_depth_image_given_beside_the_points_changes_nothing(pose):
    """detect_ground(..., depth=the points' z channel) only runs faster (Pipeline.run)."""
    fr = frame("room", 1, Pose(1.2, 20.0, 5.0), True)
    pts = CAM.backproject(fr.depth)
    a = ground.detect_ground(pts, CAM, pose=pose)
    b = ground.detect_ground(pts, CAM, pose=pose, depth=fr.depth)
    assert a.found and b.found
    assert np.array_equal(a.mask, b.mask) and np.array_equal(a.hole_mask, b.hole_mask)
    assert np.array_equal(a.plane, b.plane) and a.pose == b.pose
    assert np.array_equal(a.height_m, b.height_m, equal_nan=True)


def test_default_parameters_are_the_authors():
    p = ground.DCGDParams()
    assert (p.dz_m, p.h_err_m, p.size_err, p.z_min_m, p.z_max_m) == (0.015, 0.020, 3, 0.8, 4.0)


SMALL = Camera(fx=60.0, fy=60.0, cx=31.5, cy=23.5, width=64, height=48)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    nan_frac=st.floats(0.0, 1.0),
    lo=st.floats(0.0, 5.0),
    span=st.floats(0.0, 5.0),
    method=st.sampled_from(["dcgd", "ransac"]),
    tilt=st.booleans(),
)
def test_random_depth_never_crashes(seed, nan_frac, lo, span, method, tilt):
    rng = np.random.default_rng(seed)
    depth = (lo + span * rng.random((48, 64))).astype(np.float32)
    depth[rng.random((48, 64)) < nan_frac] = np.nan
    pose = Pose(1.0, 30.0, 5.0) if tilt else None
    res = ground.detect_ground(SMALL.backproject(depth), SMALL, method=method, pose=pose)
    assert res.mask.shape == res.hole_mask.shape == (48, 64)
    assert res.mask.dtype == bool and res.hole_mask.dtype == bool
    assert not (res.mask & res.hole_mask).any()
    if tilt:  # a given pose is kept, and so is the floor it puts in view, however small
        assert res.pose == pose and res.found == (res.mask.sum() >= ground.DCGDParams().min_ground_pixels)
    else:
        assert res.found == bool(res.mask.any())
    if res.found:
        assert res.plane is not None and math.isfinite(res.pose.height_m)
    else:
        assert res.warnings
        assert tilt or res.pose is None


def _little_floor(pose: Pose, n_floor: int = 1200):
    """A "hole" frame of which only ``n_floor`` floor pixels (a patch) and the hole's pixels
    keep their readings: a camera that sees little floor, e.g. close to furniture."""
    fr = frame("hole", 0, pose, False)
    depth = np.full_like(fr.depth, np.nan)
    rows, cols = np.nonzero(fr.ground_mask & np.isfinite(fr.depth) & (fr.depth > 1.0) & (fr.depth < 3.5))
    keep = np.argsort(np.hypot(rows - rows.mean(), cols - cols.mean()))[:n_floor]  # one compact patch
    depth[rows[keep], cols[keep]] = fr.depth[rows[keep], cols[keep]]
    with np.errstate(invalid="ignore"):
        deep = fr.hole_mask & (fr.points_ground[..., 1] < -0.15) & (fr.depth < 4.0)
    depth[deep] = fr.depth[deep]
    return fr, depth, rows[keep], cols[keep], deep


def test_given_pose_with_little_floor_keeps_its_floor_and_holes():
    """A given pose (an IMU) is trusted: with fewer floor pixels than min_ground_pixels
    (1,200 < 1,500) the floor is still floor and the holes still holes. Emptying the masks
    but keeping the pose turned the floor patch into an obstacle and dropped the holes."""
    pose = POSES[1]
    fr, depth, rr, cc, deep = _little_floor(pose)
    assert deep.sum() > 500
    res = ground.detect_ground(CAM.backproject(depth), CAM, pose=pose)
    assert res.pose == pose and not res.estimated
    assert res.mask[rr, cc].mean() > 0.95 and res.hole_mask[deep].mean() > 0.9
    assert not res.occupied()[rr, cc].any()
    assert not res.found and any("only" in w for w in res.warnings)


def test_known_height_alone_estimates_pitch_and_roll():
    """Pose(height, NaN, NaN): the height is used as given, pitch and roll come from the floor."""
    for pose in POSES[1:]:
        fr = frame("room", 0, pose, True)
        res = ground.detect_ground(CAM.backproject(fr.depth), CAM, pose=Pose(pose.height_m, math.nan, math.nan))
        assert res.found and res.estimated and res.pose.height_m == pose.height_m
        assert abs(res.pose.pitch_deg - pose.pitch_deg) < 1.0 and abs(res.pose.roll_deg - pose.roll_deg) < 1.0
        assert np.isclose(res.plane[3], pose.height_m) and ground_iou(fr, res) >= 0.9
    wall = frame("no_ground", 0, POSES[1], True)
    assert not ground.detect_ground(CAM.backproject(wall.depth), CAM, pose=Pose(1.2, math.nan, math.nan)).found
    # a given height 0.5 m off: kept as given, but the frame does not confirm it
    fr = frame("room", 0, POSES[1], True)
    off = ground.detect_ground(CAM.backproject(fr.depth), CAM, pose=Pose(POSES[1].height_m + 0.5, math.nan, math.nan))
    assert not off.found and off.pose.height_m == POSES[1].height_m + 0.5 and any("height" in w for w in off.warnings)


def test_a_noisy_floor_widens_its_own_band():
    """A floor noisier than the Kinect v1 model (time of flight on a dark carpet: ~2.5 cm)
    is still floor: the band grows with the noise measured on the frame's floor, so the
    floor does not come out as a carpet of pixels that links the objects standing on it."""
    from semsynth.pipeline import Pipeline

    cam = Camera.preset("kinect2")
    objs = [prim.box_between((-0.9, 0.0, 2.2), (-0.4, 0.45, 2.7)), prim.box_between((0.4, 0.0, 2.2), (0.9, 0.7, 2.7))]
    scene = SceneSpec(objects=[PlacedMesh(m, "box") for m in objs], floor=prim.floor_with_hole((-5, 5, -1, 8), None))
    frame = render(scene, cam, Pose(1.2, 20.0, 0.0), noise=False, seed=2)
    depth = frame.depth.copy()
    floor = (frame.instance < 0) & (depth > 0)
    import cv2  # the noise of a real dark carpet is patchy: blur white noise over ~3 px

    field = cv2.GaussianBlur(np.random.default_rng(2).normal(0.0, 1.0, depth.shape).astype(np.float32), (0, 0), 3)
    depth[floor] += (0.025 / field.std()) * field[floor]

    def floor_segments(params):
        """Scene segments made mostly of floor pixels, and segments on both boxes."""
        pipe = Pipeline(camera=cam, classifier=None)
        pipe.ground_params = params
        res = pipe.run(depth)
        seg = res.segmentation.labels
        on_floor = both = 0
        for s in res.scene["segments"]:
            ids, c = np.unique(frame.instance[seg == s["id"]], return_counts=True)
            on_floor += int(ids[c.argmax()] < 0)
            both += int(0 in ids and 1 in ids)
        return on_floor, both

    assert floor_segments(ground.DCGDParams()) == (0, 0)
    narrow = floor_segments(ground.DCGDParams(measured_noise_k=0.0))  # the model's band alone
    assert narrow[0] + narrow[1] >= 1


# ---------------------------------------------------------------------- the stream's tracked floor
@functools.cache
def _walk_frames(seed: int, kind: str):
    from semsynth.sim.walk import WalkParams, make_walk, render_walk

    walk = make_walk(seed, WalkParams(speed_m_s=1.0, fps=15.0, duration_s=1.0,
                                      appear_at_s=0.3 if kind == "furniture" else None), kind=kind)
    return list(render_walk(walk, CAM))


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, abs(float(np.dot(a[:3], b[:3]))))))


@pytest.mark.parametrize("kind", ["furniture", "hole"])
def test_tracked_floor_follows_a_walk_as_the_full_detection_does(kind):
    # Each frame's floor refitted from the previous frame's detected plane, against the true
    # pose. Measured on 6 walks of 4 s (seeds 10-12, furniture and hole rooms, 321 frames):
    # tracked median 0.19 deg / 4 mm off the truth, worst 2.9 deg / 7.6 cm; the full detection
    # median 0.17 deg, worst 36.9 deg (a frame where DCGD locked on the pit). Bounds here: the
    # worst of those plus a margin.
    frames = _walk_frames(13, kind)
    prev = None
    tracked = 0
    for wf in frames:
        full = ground.detect_ground(CAM.backproject(wf.frame.depth), CAM)
        true = np.asarray(wf.walk_pose.pose.floor_plane_cam())
        if prev is not None:
            tr = ground.track_ground(wf.frame.depth, CAM, prev)
            if tr is not None:
                tracked += 1
                assert tr.found and tr.method == "dcgd+tracked"
                assert _angle(tr.plane, true) < 3.5
                assert abs(tr.plane[3] - true[3]) < 0.08
                # the same per-pixel decision as the full detection's, from the depth alone
                assert iou(tr.mask, full.mask) > 0.9
                assert tr.in_range.shape == full.mask.shape
        prev = full.plane if full.found else None
    assert tracked >= len(frames) - 3  # refused only where the plane jumps (none expected here)


def test_tracked_floor_equals_the_full_decision_for_the_same_plane():
    # given the full detection's plane as the prior on the same frame, the refit lands on it
    # and the masks come out as the full detection's (float rounding aside)
    wf = _walk_frames(13, "hole")[3]
    full = ground.detect_ground(CAM.backproject(wf.frame.depth), CAM)
    tr = ground.track_ground(wf.frame.depth, CAM, full.plane)
    assert tr is not None
    assert _angle(tr.plane, full.plane) < 0.2 and abs(tr.plane[3] - full.plane[3]) < 0.005
    assert iou(tr.mask, full.mask) > 0.98
    assert iou(tr.hole_mask, full.hole_mask) > 0.9 or (not full.hole_mask.any() and not tr.hole_mask.any())


def test_tracked_floor_refuses_a_prior_far_from_the_frame():
    wf = _walk_frames(13, "furniture")[2]
    true = wf.walk_pose.pose
    # a prior 15 degrees off in pitch: whatever the refit finds is too far from it, or nothing
    off = np.asarray(Pose(true.height_m, true.pitch_deg + 15.0, true.roll_deg).floor_plane_cam())
    assert ground.track_ground(wf.frame.depth, CAM, off) is None
    # a prior 0.5 m too low (the floor then lies outside the search band)
    low = np.asarray(Pose(true.height_m + 0.5, true.pitch_deg, true.roll_deg).floor_plane_cam())
    assert ground.track_ground(wf.frame.depth, CAM, low) is None
    with pytest.raises(InputError, match="camera"):
        ground.track_ground(wf.frame.depth[:100], CAM, off)


def _design_room(seed: int, sensor: str):
    """benchmarks/real_frames.py's rendered_room recipe (a furniture room, held-out styles,
    a worn camera's pose jitter and the sensor model) for one of benchmarks/ground_rooms.py's
    design seeds."""
    from semsynth.sim import render_worn

    return render_worn(make_scene(seed, kind="furniture", furniture=True, styles="held_out"), sensor, seed)


# A bathtub (its rim 0.51 m up) and two beds (tops 0.61 and 0.54 m up) filling the lower image,
# the floor only beyond them and in a corner: before the raised-top test all three were taken
# for the floor (camera heights 0.575, 0.645 and 0.606 m against the true 1.086, 1.254 and
# 1.144 m). The second bed's top lies 2.8 deg off the floor, which then spreads over the levels
# along its normal: the floor is found by the search among the points below the top.
RAISED_ROOMS = [(950030, "realsense_d435"), (950035, "kinect2"), (950192, "kinect1")]
RAISED_IDS = ["bathtub", "bed", "bed-tilted"]


@pytest.mark.parametrize(("seed", "sensor"), RAISED_ROOMS, ids=RAISED_IDS)
def test_a_raised_top_filling_the_lower_image_is_not_the_floor(seed, sensor):
    cam, fr = _design_room(seed, sensor)
    res = ground.detect_ground(cam.backproject(fr.depth), cam)
    assert res.found and abs(res.pose.height_m - fr.pose.height_m) < 0.03
    assert _angle(res.plane, fr.pose.floor_plane_cam()) < 1.5
    # the top is a large level at a plausible camera height: without the test it wins
    off = ground.DCGDParams(raised_side_share=1.01)  # no side can hold more than all of the level
    old = ground.detect_ground(cam.backproject(fr.depth), cam, params=off)
    assert old.found and old.pose.height_m < fr.pose.height_m - 0.4


@pytest.mark.parametrize(("seed", "sensor"), RAISED_ROOMS, ids=RAISED_IDS)
def test_the_tracked_floor_lets_go_of_a_raised_top(seed, sensor):
    # a stream locked on the top (the old decision's plane) is refused and goes to the full
    # detection, which finds the floor; the true floor as the prior is tracked
    cam, fr = _design_room(seed, sensor)
    off = ground.DCGDParams(raised_side_share=1.01)
    wrong = ground.detect_ground(cam.backproject(fr.depth), cam, params=off).plane
    assert ground.track_ground(fr.depth, cam, wrong) is None
    true = np.asarray(fr.pose.floor_plane_cam())
    tr = ground.track_ground(fr.depth, cam, true)
    assert tr is not None and abs(tr.plane[3] - true[3]) < 0.03


def test_raised_top_sides():
    # a 2 x 2 m platform 0.45 m high, 1.5-3.5 m ahead of a camera 1.2 m up pitched 20 deg:
    # its top is lined by the floor beyond it and on both sides; the floor is lined by nothing
    # lower. A camera pitched 30 deg on a ledge over a drop as wide as the view (the lower
    # floor 0.6 m down from 1.8 m on, across the whole image) has its floor lined on the far
    # side only: it stays the floor, and the drop stays holes.
    pose = Pose(1.2, 20.0, 0.0)
    p = ground.DCGDParams()
    scene = built_scene(prim.floor_with_hole((-6, 6, -1, 10), None), [(prim.box((2.0, 0.45, 2.0), 0.0, 2.5), "box")])
    fr = render(scene, CAM, pose, noise=True, seed=2)
    pts = CAM.backproject(fr.depth)
    grid = (np.ascontiguousarray(pts[::2, ::2]), ground._in_range(pts[::2, ::2, 2], p))
    floor = np.asarray(pose.floor_plane_cam())
    top = floor.copy()
    top[3] -= 0.45
    assert ground._raised_top(grid, top, p, p.ransac_threshold_m)
    assert not ground._raised_top(grid, floor, p, p.ransac_threshold_m)
    ledge = built_scene(prim.floor_with_hole((-6, 6, -1, 1.8), None) + [prim.floor_rect(-6, 6, 1.8, 10, y=-0.6)])
    pose = Pose(1.2, 30.0, 0.0)
    floor = np.asarray(pose.floor_plane_cam())
    fr = render(ledge, CAM, pose, noise=True, seed=2)
    pts = CAM.backproject(fr.depth)
    grid = (np.ascontiguousarray(pts[::2, ::2]), ground._in_range(pts[::2, ::2, 2], p))
    assert not ground._raised_top(grid, floor, p, p.ransac_threshold_m)
    res = ground.detect_ground(pts, CAM)
    assert res.found and abs(res.pose.height_m - 1.2) < 0.02
    with np.errstate(invalid="ignore"):
        deep = res.in_range & (fr.points_ground[..., 1] < -0.3)
    assert deep.sum() > 5000 and (res.hole_mask & deep).sum() >= 0.9 * deep.sum()


def test_a_pit_in_a_corner_of_the_view_stays_a_pit():
    # a pit 0.5 m deep filling the far left of the view (x < 0.6 m, from 1.2 m ahead on) of a
    # camera 1.2 m up pitched 45 deg lines the floor on two adjacent sides (far 0.54, left
    # 0.21 of its pixels): not a raised top, the floor stays the floor and the pit holes
    pose = Pose(1.2, 45.0, 0.0)
    hole = (-6.0, 0.6, 1.2, 10.0)
    fr = render(built_scene(prim.floor_with_hole((-6, 6, -1, 10), hole) + prim.pit(hole, 0.5)), CAM, pose,
                noise=True, seed=2)
    p = ground.DCGDParams()
    pts = CAM.backproject(fr.depth)
    grid = (np.ascontiguousarray(pts[::2, ::2]), ground._in_range(pts[::2, ::2, 2], p))
    assert not ground._raised_top(grid, np.asarray(pose.floor_plane_cam()), p, p.ransac_threshold_m)
    res = ground.detect_ground(pts, CAM)
    assert res.found and abs(res.pose.height_m - 1.2) < 0.02
    with np.errstate(invalid="ignore"):
        deep = fr.hole_mask & res.in_range & (fr.points_ground[..., 1] < -0.15)
    assert deep.sum() > 5000 and (res.hole_mask & deep).sum() >= 0.9 * deep.sum()


def test_decide_height_is_the_plane_distance_in_float32():
    # _decide's height (one cv2.transform pass): n . p + d to float32 rounding, NaN kept
    from semsynth.perception.ground import DCGDParams, _decide

    cam = Camera.preset("kinect1")
    rng = np.random.default_rng(6)
    depth = rng.uniform(0.8, 4.0, (cam.height, cam.width)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = np.nan
    pts = cam.backproject(depth)
    plane = Pose(1.2, 15.0, -3.0).floor_plane_cam()
    height, ground, hole = _decide(pts, depth, None, plane, DCGDParams())
    want = pts.astype(np.float64) @ plane[:3] + plane[3]
    assert height.dtype == np.float32 and height.shape == depth.shape
    np.testing.assert_array_equal(np.isnan(height), np.isnan(want))
    np.testing.assert_allclose(height, want, atol=2e-6)
    assert not (ground & hole).any() and not ground[np.isnan(depth)].any()


def test_hypothesis_scores_are_the_plain_ones():
    # _scores' (hypotheses, points) matrix gives the scores of the (points, hypotheses) one
    # as first written, bit for bit: random clouds and planes, and a rendered room's floor
    p = ground.DCGDParams()
    gen = np.random.default_rng(5)
    scene = make_scene(seed=2, kind="room")
    fr = render(scene, CAM, scene.pose, noise=True, seed=2)
    room = CAM.backproject(fr.depth)[::2, ::2].reshape(-1, 3)
    room = room[np.isfinite(room[:, 2])]
    room = room[:: len(room) // 2000].astype(np.float64)  # spread over the whole view
    clouds = [room] + [gen.uniform(-3, 3, (int(gen.integers(3, 3000)), 3)) for _ in range(5)]
    floor = scene.pose.floor_plane_cam()
    best = []
    for pts in clouds:
        normals = gen.standard_normal((64, 3))
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        ds = gen.uniform(-2, 2, 64)
        normals[0], ds[0] = floor[:3], floor[3]  # the true floor among the hypotheses
        signed = pts @ normals.T + ds[None, :]
        want = ((np.abs(signed) < p.ransac_threshold_m).sum(axis=0)
                - p.below_weight * (signed < -p.below_m).sum(axis=0))
        got = ground._scores(pts, normals, ds, p.ransac_threshold_m, p)
        np.testing.assert_array_equal(got, want)
        best.append(int(np.argmax(got)))
    assert best[0] == 0  # the room's floor wins there: not only empty counts compared


def test_rise_test_reads_the_depth_image_as_the_points_z_channel():
    # _drop_vertical gathers a contiguous depth image flat and a strided z channel 2-D:
    # the same floor pixels un-marked either way
    scene = make_scene(seed=4, kind="room")
    fr = render(scene, CAM, scene.pose, noise=True, seed=4)
    pts = CAM.backproject(fr.depth)
    p = ground.DCGDParams()
    plane = scene.pose.floor_plane_cam()
    height, mask, _ = ground._decide(pts, fr.depth, None, plane, p)
    a, b = mask.copy(), mask.copy()
    ground._drop_vertical(a, height, np.ascontiguousarray(fr.depth), float(plane[3]), CAM.fy, p)
    ground._drop_vertical(b, height, pts[..., 2], float(plane[3]), CAM.fy, p)
    np.testing.assert_array_equal(a, b)
    assert 0 < np.count_nonzero(a) < np.count_nonzero(mask)  # some pixels were un-marked


def _lowest_gathered(points, valid, p):
    """The reference form of DCGD step 2 (ground._lowest_in_cuts), on a gather of the valid
    points: per (depth cut, column) cell the largest camera y, and the pixels that reach it."""
    w = valid.shape[1]
    n_cuts = int(np.floor((p.z_max_m - p.z_min_m) / p.dz_m)) + 1
    flat = np.flatnonzero(valid)
    pts = points.reshape(-1, 3)[flat]
    key = np.clip(((pts[:, 2] - p.z_min_m) / p.dz_m).astype(np.int64), 0, n_cuts - 1) * w + flat % w
    best = np.full(n_cuts * w, -np.inf, dtype=np.float32)
    np.maximum.at(best, key, pts[:, 1])
    winner = pts[:, 1] >= best[key]
    return flat[winner], key[winner], best


def test_dcgd_on_the_planes_is_dcgd_on_the_gathered_points():
    # DCGD's step 2 over the whole grid's y and z planes (invalid pixels keyed apart) keeps
    # the pixels, cells and heights the gather of the valid points keeps, in the same
    # order: rendered rooms, stairs down, the range's own mask and random holes in it; the
    # candidates are the same from the given planes and from the cloud's own channels; and
    # _sub_cloud's planes are the decimated cloud's channels
    p = ground.DCGDParams()
    gen = np.random.default_rng(9)
    kept = 0
    for seed, kind in ((1, "room"), (2, "stairs_down"), (3, "furniture")):
        scene = make_scene(seed=seed, kind=kind)
        depth = render(scene, CAM, scene.pose, noise=True, seed=seed).depth
        sub, y, z = ground._sub_cloud(depth, CAM, 2)
        np.testing.assert_array_equal(sub, CAM.backproject(depth)[::2, ::2])
        np.testing.assert_array_equal(y, sub[..., 1])
        np.testing.assert_array_equal(z, sub[..., 2])
        valid = ground._in_range(depth, p)[::2, ::2]
        for mask in (valid, valid & (gen.random(valid.shape) < 0.7), np.zeros_like(valid)):
            for got, want in zip(ground._lowest_in_cuts((y, z), mask, p), _lowest_gathered(sub, mask, p),
                                 strict=True):
                np.testing.assert_array_equal(got, want)
            cands = ground._dcgd_index(sub, mask, p, planes=(y, z))
            np.testing.assert_array_equal(ground._dcgd_index(sub, mask, p), cands)
            kept += cands.size
    assert kept > 1000  # candidates were compared, not only empty sets

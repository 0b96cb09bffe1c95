"""Temporal fusion (pose, registration, tracks, label evidence) and refresh-aware display updates."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from semsynth.perception.camera import Camera, Pose
from semsynth.stream.tracking import (
    LabelEvidence,
    Observation,
    PoseTracker,
    RegistrationParams,
    Tracker,
    TrackParams,
    WorldPose,
    register_2d,
    surface_normals,
)
from semsynth.stream.updates import PartialPinDisplay, UpdateScheduler, feelable
from semsynth.tactile.device import load_device

# ---------------------------------------------------------------- label evidence


def test_one_odd_frame_never_flips_a_label():
    ev = LabelEvidence()
    for _ in range(5):
        ev.add("sit", 0.95)
    assert ev.label == "sit"
    ev.add("put_on", 0.9)
    ev.add(None, 0.5)
    assert ev.label == "sit"


def test_consistent_new_evidence_does_switch():
    ev = LabelEvidence()
    ev.add("sit", 0.9)
    assert ev.current is None  # one frame decides nothing
    ev.add("sit", 0.9)
    assert ev.label == "sit"
    for _ in range(8):
        ev.add("put_on", 0.95)
    assert ev.label == "put_on"
    assert ev.prob == pytest.approx(0.95, abs=0.01)


# ---------------------------------------------------------------- registration


def _room_scan(rng):
    """A virtual scan of two walls and a box: outlines the camera sees, [x, z] in metres."""
    wall = np.stack([np.full(80, -1.5), np.linspace(0.5, 4.0, 80)], axis=1)
    back = np.stack([np.linspace(-1.5, 1.5, 60), np.full(60, 4.0)], axis=1)
    box = np.concatenate([np.stack([np.linspace(0.2, 0.8, 15), np.full(15, 2.0)], axis=1),
                          np.stack([np.full(12, 0.2), np.linspace(2.0, 2.5, 12)], axis=1)])
    return np.concatenate([wall, back, box]) + rng.normal(0, 0.005, (167, 2))


@pytest.mark.parametrize("motion", [(0.0, 0.07, 0.0), (0.0, 0.0, -0.07), (0.01, 0.05, 0.04)])
def test_scan_registration_recovers_a_step_and_a_turn(motion):
    rng = np.random.default_rng(1)
    world = _room_scan(rng)
    pose = WorldPose(motion[0], motion[1], motion[2], Pose(1.2, 15.0, 0.0), True, True)
    scan = pose.to_ground_xz(world) + rng.normal(0, 0.005, world.shape)  # what the moved camera sees
    tree = cKDTree(world)
    est, ok = register_2d(scan, tree, world, surface_normals(world, tree), np.zeros(3), RegistrationParams())
    assert ok
    assert est[:2] == pytest.approx(motion[:2], abs=0.01)
    assert est[2] == pytest.approx(motion[2], abs=math.radians(0.5))


def test_registration_refuses_a_lone_wall():
    """Walking along one straight wall leaves the motion along it free: the prediction is kept."""
    wall = np.stack([np.full(100, -1.0), np.linspace(0.5, 4.0, 100)], axis=1)
    tree = cKDTree(wall)
    guess = np.array([0.0, 0.05, 0.0])
    est, ok = register_2d(wall + [0, -0.05], tree, wall, surface_normals(wall, tree), guess, RegistrationParams())
    assert not ok and np.array_equal(est, guess)


def test_no_ground_keeps_the_last_good_pose_with_a_warning():
    pt = PoseTracker()
    pose, own, w = pt.update_ground(Pose(1.2, 15.0, 1.0))
    assert own and not w
    pose2, own2, w2 = pt.update_ground(None)
    assert pose2 == pose and not own2 and "kept the last good camera pose" in w2[0]
    pose3, own3, w3 = pt.update_ground(Pose(0.7, 15.0, 1.0))  # a table top taken for the floor
    assert pose3 == pose and not own3 and "jumped" in w3[0]


# ---------------------------------------------------------------- tracks


def _obs(x, z, half=0.25, idx=0, rng=None):
    sq = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    if rng is not None:
        sq = sq + rng.normal(0, 0.01, sq.shape)
    fp = sq + [x, z]
    return Observation(idx, np.array([x, 0.4, z]), fp, (2 * half) ** 2, 0.8, 0.0, 1, 1, 1000)


def test_track_survives_short_occlusion_and_footprint_stays_put():
    rng = np.random.default_rng(0)
    tr = Tracker(TrackParams(occlusion_s=1.0))
    fps = 15.0
    shown = []
    for i in range(10):
        x, z = 0.3 + rng.normal(0, 0.02), 2.0 + rng.normal(0, 0.02)  # per-frame centroid noise 2 cm
        tracks = tr.update([_obs(x, z, rng=rng)], i / fps)
        shown.append(tracks[0].shown_centroid_w.copy())
    assert len(tr.tracks) == 1 and tr.tracks[0].confirmed
    moves = [np.hypot(*(b - a)[[0, 2]]) for a, b in zip(shown, shown[1:], strict=False)]
    assert sum(m > 0 for m in moves) <= 1  # the shown footprint moved at most once, not every frame
    tid = tr.tracks[0].id
    for i in range(10, 20):  # 0.67 s unseen: someone walks between
        tr.update([], i / fps)
    assert [t.id for t in tr.tracks] == [tid]
    tracks = tr.update([_obs(0.31, 2.01)], 20 / fps)
    assert [t.id for t in tracks] == [tid] and tracks[0].seen_now
    for i in range(21, 40):
        tr.update([], i / fps)
    assert tr.tracks == []  # gone after more than occlusion_s


def test_an_object_seen_again_gets_its_track_and_label_back():
    """Looked away for 3 s (beyond occlusion_s, within memory_s): the object comes back as
    its old track with its votes, even if a young track took its first view again."""
    tr = Tracker(TrackParams(occlusion_s=1.0, memory_s=20.0))
    for i in range(6):
        tracks = tr.update([_obs(0.3, 2.0)], i / 15.0)
        tracks[0].evidence.add("sit", 0.95)
    tid = tracks[0].id
    assert tracks[0].evidence.label == "sit"
    for i in range(6, 50):
        assert all(t.id == tid for t in tr.update([], i / 15.0))
    assert tr.tracks == [] and [t.id for t in tr.lost] == [tid]
    # back edge first, 0.6 m off (beyond the 0.5 m gate): a young track, then the full view
    young = tr.update([_obs(0.9, 2.0, half=0.05)], 50 / 15.0)
    assert [t.id for t in young] != [tid]
    back = tr.update([_obs(0.6, 2.0)], 51 / 15.0)  # the young track's segment, now near the old
    assert [t.id for t in back] == [tid] and back[0].evidence.label == "sit" and tr.lost == []
    # a merged piece: a larger segment whose centroid moved 0.7 m but still covers the track
    merged = tr.update([_obs(back[0].centroid_w[0] + 0.7, 2.0, half=0.8)], 52 / 15.0)
    assert [t.id for t in merged] == [tid]


def test_a_moved_object_gets_its_footprint_moved():
    tr = Tracker()
    for i in range(5):
        tr.update([_obs(0.0, 2.0)], i / 15)
    for i in range(5, 15):
        tracks = tr.update([_obs(0.3, 2.0)], i / 15)  # pushed 30 cm to the right
    assert tracks[0].shown_centroid_w[0] > 0.15


# ---------------------------------------------------------------- display updates


def test_feelable_ignores_one_pin_edges_and_single_pins():
    diff = np.zeros((20, 20), bool)
    diff[5:12, 8] = True  # an edge moving by one pitch
    diff[15, 3] = True
    assert not feelable(diff)
    diff[2:4, 2:4] = True
    assert feelable(diff)


def test_dotpad_partial_update_draws_lines_in_order_and_locks_touch():
    spec = load_device("dotpad")
    disp = PartialPinDisplay(spec)
    frame = np.zeros((spec.rows, spec.cols), np.int8)
    frame[30:34, 10:20] = 1  # one 4-row line, 10 -> 11 ... (rows 28-31 and 32-35: two lines)
    done = disp.show_units(frame, 0.0, [(32, 35), (28, 31)])
    per_line = spec.refresh_s * 4 / spec.rows
    assert done == pytest.approx([per_line, 2 * per_line])
    mid = disp.state(per_line * 1.01)
    assert mid.levels[32:34, 10:20].min() == 1  # the first line sent is drawn
    assert mid.levels[30:32, 10:20].max() == 0  # the second is not yet
    assert mid.refreshing and not mid.touch_allowed
    end = disp.state(2 * per_line + 1e-6)
    assert np.array_equal(end.levels[30:34, 10:20], frame[30:34, 10:20]) and end.touch_allowed


def test_scheduler_waits_while_busy_and_sends_urgent_changes_first():
    spec = load_device("dotpad")
    sch = UpdateScheduler(spec)
    blank = np.where(spec.active_mask(), 0, -1).astype(np.int8)
    upd, why = sch.offer(blank, 0.0, [], [], {}, None)
    assert upd is not None and not upd.partial  # the first frame goes whole
    f1 = blank.copy()
    f1[4:8, 10:14] = 1  # far: line 1
    f1[36:40, 20:24] = 1  # near: line 9, urgent
    assert sch.offer(f1, 1.0, ["new obstacle"], [(36, 39)], {}, None) == (None, "device busy")
    upd, why = sch.offer(f1, 2.5, ["new obstacle"], [(36, 39)], {7: (36, 39)}, None)
    assert why == "urgent" and upd.partial and upd.units == [(36, 39), (4, 7)]
    assert upd.felt_at((36, 39)) == pytest.approx(2.5 + spec.refresh_s * 4 / spec.rows)
    f2 = f1.copy()
    f2[20, 30] = 1  # a single pin: not felt, not sent
    assert sch.offer(f2, 5.0, [], [], {}, None) == (None, "change not feelable")


# ---------------------------------------------------------------- the whole stream on a rendered walk

SMALL = Camera(fx=291.3, fy=291.3, cx=156.5, cy=119.2, width=320, height=240, name="small")


@pytest.fixture(scope="module")
def walk_frames():
    from semsynth.sim.walk import WalkParams, make_walk, render_walk

    walk = make_walk(1, WalkParams(duration_s=3.0, fps=10.0, appear_at_s=1.0, appear_ahead_m=2.0))
    assert walk.appear_index is not None
    return walk, list(render_walk(walk, SMALL))


def test_stream_tracks_the_walk_and_flags_the_new_obstacle(walk_frames):
    from semsynth.stream.run import StreamProcessor

    walk, frames = walk_frames
    proc = StreamProcessor(camera=SMALL, device="graphiti", classifier=None)
    recs = [proc.process(f.frame.depth, f.t, f.index, trusted=True).record for f in frames]
    json.dumps(recs)  # every line is JSON
    # odometry: the estimated walk matches the true one (relative to the first frame)
    t0, tn = frames[0].walk_pose, frames[-1].walk_pose
    est = recs[-1]["pose"]
    true_dz = (tn.z_m - t0.z_m) * math.cos(t0.yaw_rad) + (tn.x_m - t0.x_m) * math.sin(t0.yaw_rad)
    assert est["z_m"] == pytest.approx(true_dz, abs=0.15)
    assert est["yaw_deg"] == pytest.approx(math.degrees(tn.yaw_rad - t0.yaw_rad), abs=5.0)
    urgent = [r for r in recs if r["display"].get("urgent")]
    assert any("new obstacle" in u for r in urgent for u in r["display"]["urgent"])
    # the person stepping in is sent urgently within half a second (confirmation takes two frames)
    after = [r["t"] for r in urgent if r["t"] >= walk.appear_t
             and any("new obstacle" in u for u in r["display"]["urgent"])]
    assert after and after[0] <= walk.appear_t + 0.5
    assert all(r["display"]["why"] in ("change", "urgent", "dwell", "device busy", "no change",
                                       "change not feelable") for r in recs)


def test_an_urgent_change_cuts_a_slow_partial_update_short():
    spec = load_device("dotpad")
    sch = UpdateScheduler(spec)
    blank = np.where(spec.active_mask(), 0, -1).astype(np.int8)
    sch.offer(blank, 0.0, [], [], {}, None)
    assert sch.dwell_s == spec.refresh_s  # no touch while drawing: it stays still as long as it draws
    many = blank.copy()
    many[0:32, 5:9] = 1  # eight lines change: 1.6 s of drawing
    upd, _ = sch.offer(many, 5.0, [], [], {}, None)
    per_line = spec.refresh_s * 4 / spec.rows
    assert upd.end == pytest.approx(5.0 + 8 * per_line)
    urgent = many.copy()
    urgent[36:40, 30:34] = 1
    t = 5.0 + 2.5 * per_line  # while the third line is drawn
    new, why = sch.offer(urgent, t, ["new obstacle"], [(36, 39)], {}, None)
    assert why == "urgent" and upd.cut and len(upd.units) == 3
    assert new.t == pytest.approx(5.0 + 3 * per_line) and new.units[0] == (36, 39)
    state = sch.display.state(new.done_at[0] + 1e-6)
    assert state.levels[36:40, 30:34].min() == 1  # the obstacle is up after one more line
    # lines are drawn from the reader's side outwards: 28-31, 24-27, 20-23 were drawn before
    # the cut, the five cut short (rows 0-19) come after the obstacle
    assert state.levels[20:32, 5:9].min() == 1 and state.levels[0:20, 5:9].max() == 0
    final = sch.display.state(new.end + 1e-6).levels
    assert np.array_equal(final[spec.active_mask()], urgent[spec.active_mask()])


def test_the_floor_is_tracked_between_searches(walk_frames):
    from semsynth.stream.run import StreamParams, StreamProcessor

    walk, frames = walk_frames
    methods = {}
    final = {}
    for every in (10, 0):
        proc = StreamProcessor(camera=SMALL, device="graphiti", classifier=None,
                               params=StreamParams(full_ground_every=every))
        res = [proc.process(f.frame.depth, f.t, f.index, trusted=True) for f in frames]
        methods[every] = [r.ground.method for r in res]
        final[every] = res[-1].record["pose"]
    assert set(methods[0]) == {"dcgd"}  # 0: the full detection on every frame
    tracked = methods[10]
    assert tracked[0] == "dcgd" and tracked[10] == "dcgd" and tracked[20] == "dcgd"  # the first, then every 10th
    assert tracked.count("dcgd+tracked") >= 0.8 * (len(frames) - 3)  # the rest tracked, bar refusals
    # the odometry comes out the same either way (within what the walk's test allows)
    assert final[10]["z_m"] == pytest.approx(final[0]["z_m"], abs=0.05)
    assert final[10]["yaw_deg"] == pytest.approx(final[0]["yaw_deg"], abs=1.0)


def test_none_switch_ratio_lets_a_label_replace_none_sooner():
    from semsynth.stream.tracking import EvidenceParams, LabelEvidence

    def run(params):
        ev = LabelEvidence(params)
        for _ in range(10):  # partial views first: "none" decided
            ev.add(None, None)
        assert ev.current == "__none__"
        shown = []
        for _ in range(8):
            ev.add("sit", 0.9)
            shown.append(ev.label)
        return shown

    default = run(EvidenceParams())
    eager = run(EvidenceParams(none_switch_ratio=1.0))
    assert default.index("sit") > eager.index("sit")  # twice none's evidence against just more
    # the default is the plain switch ratio: the same as before the option existed
    assert run(EvidenceParams(none_switch_ratio=2.0)) == default


def test_stream_full_ground_search_is_detect_grounds_on_the_cloud(real_depth_path):
    """The stream's full floor search passes the depth image along (detect_ground's faster
    passes, as Pipeline.run): the same floor, masks and pose as from the cloud alone."""
    from semsynth.io.depthio import load_depth
    from semsynth.perception.ground import detect_ground
    from semsynth.stream.run import StreamProcessor

    cam = Camera.preset("kinect1")
    depth = load_depth(real_depth_path, cam)
    proc = StreamProcessor(camera=cam, device="graphiti", classifier=None)
    got = proc._ground(depth, cam, proc.pipe)  # no floor yet: the full search
    want = detect_ground(cam.backproject(depth), cam, method=proc.pipe.ground_method, params=proc.pipe.ground_params)
    assert got.found and want.found
    np.testing.assert_array_equal(got.plane, want.plane)
    np.testing.assert_array_equal(got.mask, want.mask)
    np.testing.assert_array_equal(got.hole_mask, want.hole_mask)
    assert got.pose.height_m == want.pose.height_m

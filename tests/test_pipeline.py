"""End-to-end: depth frame -> pins and scene.json, on the real frame and on sim ground truth."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from semsynth.perception.camera import Camera, Pose
from semsynth.pipeline import Pipeline, synthesize
from semsynth.sim import demo_scene, make_scene, render
from semsynth.tactile.synthesis import FOOTPRINT, PinMapper

CAM = Camera.preset("kinect1")


@pytest.fixture(scope="module")
def geometric():
    """The pipeline without the classifier: issue #2's geometry-only mapping."""
    return Pipeline(camera=CAM, classifier=None)


@pytest.fixture(scope="module")
def real_result(real_depth_path):
    return synthesize(real_depth_path, camera="kinect1", classifier=None)


def _chair(result):
    """The segment under the chair seat's front edge (pixel row 370, column 380).

    The data's README says the chair stands "about 2.3 m ahead", but the frame's own
    readings put its legs at 1.46 m and the top of its back at 2.0 m (2.3 m is the
    curtain behind it), so the checks use x 0.2 +- 0.3 m and z between 1.45 and 2.0 m;
    see tests/test_real_frame_stages.py.
    """
    k = int(result.segmentation.labels[370, 380])
    assert k >= 0
    (chair,) = [s for s in result.scene["segments"] if s["id"] == k]
    assert abs(chair["centroid_m"][0] - 0.2) <= 0.3 and 1.45 <= chair["centroid_m"][2] <= 2.0
    return chair


def test_real_frame_camera_and_chair(real_result):
    scene = real_result.scene
    assert scene["ground"]["found"] and scene["camera"]["estimated"]
    assert abs(scene["camera"]["height_m"] - 0.89) <= 0.1
    ground = real_result.ground.mask
    assert ground[-40:].mean() > 0.3 and ground[:200].mean() < 0.02  # along the bottom of the image
    chair = _chair(real_result)
    assert 0.8 <= chair["height_m"] <= 1.0


def test_real_frame_chair_lands_at_the_matching_pin(real_result):
    pins = real_result.pins
    chair = _chair(real_result)
    mapper = PinMapper(Pipeline(classifier=None).device)
    expected = mapper.to_pin(np.array([[chair["centroid_m"][0], chair["centroid_m"][2]]]))[0]
    assert np.abs(np.array(chair["pin"]) - expected).max() <= 1.0
    r, c = chair["pin"]
    assert pins[r, c] >= FOOTPRINT and chair["footprint_pins"] > 5
    # about 1.7 m ahead, 0.2 m right: (1.7 - 0.8) * 57.35 mm / 3 mm = 17 rows up from the
    # reader's edge (row 60.7), 0.2 * 57.35 / 3 = 4 columns right of the centre column 41
    assert abs(r - (61.2 - 0.5 - 0.9 * 57.35 / 3)) <= 3 and abs(c - (41 + 0.2 * 57.35 / 3)) <= 3


@pytest.mark.parametrize("pitch, roll", [(0.0, 0.0), (20.0, 5.0), (40.0, -8.0)])
def test_sim_frames_objects_become_segments_at_their_place(geometric, pitch, roll):
    scene = make_scene(seed=3, kind="room")
    frame = render(scene, CAM, Pose(1.2, pitch, roll), noise=False, seed=0)
    result = geometric.run(frame.depth)
    assert result.scene["camera"]["height_m"] == pytest.approx(1.2, abs=0.03)
    assert result.scene["camera"]["pitch_deg"] == pytest.approx(pitch, abs=1.5)
    assert result.scene["camera"]["roll_deg"] == pytest.approx(roll, abs=1.5)
    truth = [
        o
        for o in frame.objects
        if o.kind != "wall" and o.n_valid >= 1000 and 0.8 < o.visible_centroid_m[2] < 4.0
    ]
    assert truth
    found = 0
    for o in truth:
        seen = o.visible_centroid_m[[0, 2]]
        near = [
            s
            for s in result.scene["segments"]
            if np.hypot(*(np.array(s["centroid_m"])[[0, 2]] - seen)) < 0.25
        ]
        if near:
            found += 1
            best = max(near, key=lambda s: s["n_points"])
            # height as the paper measures it (90th percentile of what the camera sees)
            assert best["height_m"] == pytest.approx(o.visible_height_m, abs=0.05)
            assert best["pin"] is not None and result.pins[tuple(best["pin"])] >= FOOTPRINT
    assert found / len(truth) >= 0.95


def test_demo_scene_round_trip_through_files(tmp_path):
    from semsynth.commands.synthesize import synthesize_files

    scene = demo_scene()
    frame = render(scene, CAM, scene.pose, noise=True, seed=0)
    np.save(tmp_path / "demo.npy", np.nan_to_num(frame.depth, nan=0.0))
    (record,) = synthesize_files([tmp_path / "demo.npy"], tmp_path / "out", progress=False, classifier=None)
    folder = tmp_path / "out" / "demo"
    assert sorted(p.name for p in folder.iterdir()) == ["ground.png", "pins.npy", "pins.png", "scene.json", "segments.png"]
    pins = np.load(folder / "pins.npy")
    assert pins.dtype == np.int8 and pins.shape == (61, 83)
    saved = json.loads((folder / "scene.json").read_text())
    assert saved["schema_version"] == 1 and len(saved["segments"]) >= 3
    assert set(saved["timing_ms"]) >= {"ground", "segment", "features", "synthesis", "total"}
    assert not list(folder.glob(".*.tmp"))  # no temporary file left behind


def test_given_pose_is_used_and_reported(real_result, real_depth_path):
    """A given pose replaces the estimate: 5 cm more camera height lifts every point by 5 cm,
    so the chair (same pixels) is 5 cm taller, and the plane is the pose's."""
    est = real_result.ground.pose
    given = Pose(est.height_m + 0.05, est.pitch_deg, est.roll_deg)
    res = Pipeline(camera=CAM, classifier=None, pose=given).run(real_depth_path)
    cam = res.scene["camera"]
    assert cam["estimated"] is False and cam["height_m"] == pytest.approx(given.height_m, abs=1e-4)
    assert (cam["pitch_deg"], cam["roll_deg"]) == pytest.approx((est.pitch_deg, est.roll_deg), abs=1e-3)
    assert np.allclose(res.scene["ground"]["plane"], given.floor_plane_cam(), atol=1e-5)
    before, after = _chair(real_result), _chair(res)
    assert after["height_m"] - before["height_m"] == pytest.approx(0.05, abs=0.01)


def test_given_pose_with_little_floor_draws_no_floor_object_and_keeps_the_holes():
    """1,200 floor pixels (under the 1,500 needed to confirm a floor) seen with a given pose:
    the patch is floor, not a raised object, and the pit in view is still a hole."""
    pose = Pose(1.2, 20.0, 5.0)
    fr = render(make_scene(seed=0, kind="hole"), CAM, pose, noise=False, seed=0)
    depth = np.full_like(fr.depth, np.nan)
    rows, cols = np.nonzero(fr.ground_mask & np.isfinite(fr.depth) & (fr.depth > 1.0) & (fr.depth < 3.5))
    keep = np.argsort(np.hypot(rows - rows.mean(), cols - cols.mean()))[:1200]
    depth[rows[keep], cols[keep]] = fr.depth[rows[keep], cols[keep]]
    with np.errstate(invalid="ignore"):
        deep = fr.hole_mask & (fr.points_ground[..., 1] < -0.15) & (fr.depth < 4.0)
    depth[deep] = fr.depth[deep]
    res = Pipeline(camera=CAM, classifier=None, pose=pose).run(depth)
    assert res.scene["segments"] == [] and (res.pins >= FOOTPRINT).sum() == 0
    assert (res.pins == 0).sum() > 10 and res.scene["ground"]["hole_pixels"] > 500


@pytest.mark.parametrize("pitch, roll", [(20.0, 5.0), (35.0, -8.0)])
def test_camera_height_alone_estimates_pitch_and_roll(pitch, roll):
    """``--camera-height`` without ``--pitch/--roll``: the height as given, the tilt from the
    floor (it used to be set silently to 0, 0)."""
    import argparse

    from semsynth.commands.synthesize import add_pipeline_options, pipeline_kwargs

    ap = argparse.ArgumentParser()
    add_pipeline_options(ap)
    kwargs = pipeline_kwargs(ap.parse_args(["--camera-height", "1.2", "--no-classify"]))
    frame = render(make_scene(seed=3, kind="room"), CAM, Pose(1.2, pitch, roll), noise=True, seed=0)
    cam = Pipeline(**kwargs).run(frame.depth).scene["camera"]
    assert cam["height_m"] == 1.2 and cam["estimated"] is True
    assert cam["pitch_deg"] == pytest.approx(pitch, abs=1.0) and cam["roll_deg"] == pytest.approx(roll, abs=1.0)
    # pitch and roll without a height: the height from the floor
    kwargs = pipeline_kwargs(ap.parse_args(["--pitch", str(pitch), "--roll", str(roll), "--no-classify"]))
    cam = Pipeline(**kwargs).run(frame.depth).scene["camera"]
    assert cam["height_m"] == pytest.approx(1.2, abs=0.03) and cam["pitch_deg"] == pitch


def test_no_ground_and_no_objects_are_warnings_not_errors(geometric):
    wall = np.full((480, 640), 1.5, np.float32)  # a camera facing a wall
    res = geometric.run(wall)
    assert not res.scene["ground"]["found"] and res.scene["warnings"]
    empty = render(make_scene(seed=1, kind="empty"), CAM, Pose(1.2, 15, 0), noise=False)
    res = geometric.run(empty.depth)
    assert res.scene["ground"]["found"] and res.scene["segments"] == []
    assert any("no objects" in w for w in res.scene["warnings"])
    assert set(np.unique(res.pins)) <= {-1, 0, 1}


def test_raw_mode_and_dbscan_run(real_depth_path):
    raw = synthesize(real_depth_path, classifier=None, mode="raw")
    assert (raw.pins >= 3).sum() > 10
    db = synthesize(real_depth_path, classifier=None, segmentation="dbscan")
    # the paper's DBSCAN splits the Kinect v1 chair into parts (see test_real_frame_stages)
    assert len(db.scene["segments"]) >= 2 and db.scene["ground"]["found"]


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    fill=st.floats(0.0, 1.0),
    scale=st.floats(0.1, 6.0),
)
def test_random_depth_never_crashes(geometric, seed, fill, scale):
    rng = np.random.default_rng(seed)
    depth = (rng.random((480, 640)) * scale).astype(np.float32)
    depth[rng.random((480, 640)) > fill] = 0.0
    if not (depth > 0).any():
        depth[0, 0] = 1.0
    res = geometric.run(depth)
    assert res.pins.shape == (61, 83) and res.pins.dtype == np.int8
    json.dumps(res.scene)


def test_table_top_seen_at_a_graze_stays_one_segment(geometric):
    """A table top 0.45 m under the camera at 2.5 m: its image rows lie ~11 cm apart; the
    segmentation must not cut it in strips (each strip would be classified on its own)."""
    scene = demo_scene()
    frame = render(scene, CAM, scene.pose, noise=False, seed=0)
    result = geometric.run(frame.depth)
    (table,) = [o for o in frame.objects if o.fine_label == "table"]
    mask = (frame.instance == table.index) & np.isfinite(frame.depth) & (result.segmentation.labels >= 0)
    ids, counts = np.unique(result.segmentation.labels[mask], return_counts=True)
    assert counts.max() / counts.sum() >= 0.95, dict(zip(ids.tolist(), counts.tolist(), strict=True))


@pytest.fixture(scope="module")
def semantic():
    """The pipeline with the shipped PointNet."""
    return Pipeline(camera=CAM)


def test_real_chair_is_labelled_sit_above_the_threshold(semantic, real_depth_path):
    result = semantic.run(real_depth_path)
    chair = _chair(result)
    assert chair["label"] == "sit" and chair["prob"] > 0.85 and chair["fine_label"] in ("chair", "stool")
    # the wall and curtains go on above the view: no furniture label drawn; the walls
    # (perception.walls) are not even sent to the network (Pipeline._classify): raw_label null
    top = set(np.unique(result.segmentation.labels[:3]).tolist())
    tall = [s for s in result.scene["segments"] if s["id"] in top and s["height_m"] >= 1.4]
    assert tall and all(s["label"] is None and s["treads"] == 0 for s in tall)
    walls = [s for s in tall if s["label_reason"] == "wall"]
    assert walls and all(s["raw_label"] is None and s["fine_label"] is None for s in walls)
    # the rest (curtains) classified and not drawn: the network alone put them below its
    # threshold (put_in at 0.836); the fusion head (an option) calls them other
    assert all(s["label_reason"] in ("below_threshold", "other") and s["raw_label"] is not None
               for s in tall if s not in walls)
    r, c = chair["pin"]
    pattern = semantic.label_set.label_for("sit").pattern
    window = result.pins[r - 2 : r + 3, c - 2 : c + 3]
    assert np.all(window[pattern == -2] == 3 + chair["height_class"])


def test_demo_scene_shows_its_classes_and_their_labels(semantic):
    scene = demo_scene()
    frame = render(scene, CAM, scene.pose, noise=True, seed=0)
    result = semantic.run(frame.depth)
    labels = {s["label"] for s in result.scene["segments"]}
    # the dresser at the far left edge stays under the 0.85 threshold (p ~ 0.8) from this view
    assert {"sit", "put_on", "stairs_up"} <= labels
    for s in result.scene["segments"]:
        if s["label"] is not None:
            assert s["prob"] >= 0.85
            pattern = semantic.label_set.label_for(s["label"]).pattern
            r, c = s["pin"]
            window = result.pins[r - 2 : r + 3, c - 2 : c + 3]
            assert np.all(window[pattern == -2] == 3 + s["height_class"]), s


def test_the_default_classifier_is_loaded_once():
    """synthesize() builds a Pipeline per call; the shipped weights must not be read each time."""
    assert Pipeline().classifier is Pipeline(camera="kinect2").classifier


def _prediction(probs: dict):
    from semsynth.classes import SemanticClass
    from semsynth.learning.classify import Prediction

    probs = {SemanticClass(k): float(v) for k, v in probs.items()}
    best = max(probs, key=probs.__getitem__)
    return Prediction(best, None, probs[best], None, probs)


def test_stairs_without_treads_fall_back_to_the_best_other_class():
    """A stairs answer the treads contradict is read as p(c) / (1 - p(stairs)) (Pipeline._classify)."""
    from semsynth.perception.stairs import Treads

    pipe = Pipeline(camera=Camera.preset("kinect1"), prob_threshold=0.85)  # the shipped network
    no_step, step = Treads(), Treads(first_step=True)
    # 0.045 of the 0.05 left is sit: 0.9 given "not stairs"
    sofa = _prediction({"stairs": 0.95, "sit": 0.045, "put_on": 0.005, "put_in": 0.0, "bathtub": 0.0, "toilet": 0.0})
    assert pipe._verdict(sofa, no_step, stairwell=False) == ("sit", None)
    assert pipe._verdict(sofa, step, stairwell=False) == ("stairs", None)  # a first step: stairs
    # the rest split: nothing is sure once stairs is ruled out
    split = _prediction({"stairs": 0.9, "sit": 0.05, "put_on": 0.05, "put_in": 0.0, "bathtub": 0.0, "toilet": 0.0})
    assert pipe._verdict(split, no_step, stairwell=False) == (None, "stairs_without_treads")
    # ... unless a nearer segment hides where its first steps would be (HIDDEN_FOOT_SHARE)
    assert pipe._verdict(split, no_step, stairwell=False, foot_hidden=True) == ("stairs", None)
    # on a wall the fallback does not apply (the wall rule comes first)
    assert pipe._verdict(sofa, no_step, stairwell=False, wall=True) == (None, "wall")
    # an unsure stairs answer stays below the threshold
    unsure = _prediction({"stairs": 0.6, "sit": 0.4, "put_on": 0.0, "put_in": 0.0, "bathtub": 0.0, "toilet": 0.0})
    assert pipe._verdict(unsure, no_step, stairwell=False) == (None, "below_threshold")


def test_a_segment_no_pin_shows_is_left_out_of_the_scene(geometric):
    """A box 0.55-0.75 m ahead on the floor, seen by a camera 1.4 m up pitched 40 degrees
    down: its readings lie 0.9-1.1 m along the camera's axis (inside the 0.8-4.0 m
    pass-through) but nearer than the pin area's 0.8 m on the floor, so no pin shows it; it
    is not described (scene.json, segments.png), while a box at 2 m is."""
    from semsynth.io.outputs import segment_image
    from semsynth.sim import primitives as prim
    from semsynth.sim.scene import PlacedMesh, SceneSpec

    near = PlacedMesh(prim.box((0.4, 0.6, 0.2), 0.0, 0.65), "box")
    far = PlacedMesh(prim.box((0.5, 0.7, 0.5), 0.0, 2.0), "box")
    spec = SceneSpec(objects=[near, far], floor=prim.floor_with_hole((-3.0, 3.0, -1.0, 6.0), None))
    pose = Pose(1.4, 40.0, 0.0)
    frame = render(spec, CAM, pose, noise=False, seed=0)
    assert (frame.instance == 0).sum() > 2000  # the near box is well in view
    result = Pipeline(camera=CAM, classifier=None, pose=pose).run(frame.depth)
    seg = segment_image(result).astype(np.int64) - 1
    assert (seg[frame.instance == 0] < 0).all()
    ids, counts = np.unique(seg[frame.instance == 1], return_counts=True)
    assert counts[ids >= 0].sum() >= 0.9 * counts.sum()
    assert all(s["footprint_pins"] > 0 for s in result.scene["segments"])
    assert [s["id"] for s in result.scene["segments"]] == list(range(len(result.scene["segments"])))
    assert result.segmentation.n_segments == len(result.segments) == len(result.labels) == len(result.objects)
    assert any("outside the pin area left out" in w for w in result.scene["warnings"])


def test_freed_memory_is_kept_for_the_next_frame(monkeypatch):
    """keep_freed_memory raises glibc's trim and mmap thresholds once (the CLI calls it):
    a frame's large arrays then reuse the last frame's pages instead of faulting in new
    ones. SEMSYNTH_KEEP_FREED_MEMORY=0 leaves malloc alone."""
    import resource
    import sys

    from semsynth.pipeline import keep_freed_memory

    monkeypatch.setenv("SEMSYNTH_KEEP_FREED_MEMORY", "0")
    assert keep_freed_memory.__wrapped__() is False
    monkeypatch.delenv("SEMSYNTH_KEEP_FREED_MEMORY")
    if not sys.platform.startswith("linux"):
        return
    assert keep_freed_memory.__wrapped__() is True
    pipe = Pipeline(classifier=None)  # the library itself leaves malloc alone: called above
    depth = render(make_scene(seed=1, kind="room"), Camera.preset("kinect1"), Pose(1.1, 10.0, 0.0), noise=True,
                   seed=1).depth
    pipe.run(depth)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(3):
        pipe.run(depth)
    # without it: ~1,900-2,800 faults a frame on the real Kinect frame (a VGA plane alone is 300 pages)
    assert (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 3 < 300


def test_a_wrong_depth_scale_is_asked_about_where_no_floor_is_found():
    """The real TUM frame (millimetres, as ../shared stores it) read with TUM's 5,000 units a
    metre comes out 5 x too near: no floor, and one line asking about the scale; read right,
    the floor is found and nothing is asked; a .npy frame (metres) is never asked about."""
    from conftest import SHARED, skip_or_fail_without

    folder = SHARED / "data" / "real" / "tum_open3d"
    skip_or_fail_without(folder)
    cam = Camera.from_yaml(folder / "camera.yaml")
    wrong = Pipeline(camera=cam, classifier=None, depth_scale=5000).run(folder / "depth.png")
    asked = [w for w in wrong.scene["warnings"] if "depth scale" in w]
    assert wrong.ground.pose is None and len(asked) == 1 and "0.48 m" in asked[0]
    right = Pipeline(camera=cam, classifier=None).run(folder / "depth.png")
    assert right.ground.pose is not None and not any("depth scale" in w for w in right.scene["warnings"])
    near = np.where(np.isfinite(right.depth), right.depth / 5, np.nan)
    as_array = Pipeline(camera=cam, classifier=None).run(near)
    assert as_array.ground.pose is None and not any("depth scale" in w for w in as_array.scene["warnings"])

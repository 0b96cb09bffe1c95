"""Walls segmented apart (#11): furniture against a wall must not join it, and a cupboard's
front with the wall visible behind it is no wall."""

from __future__ import annotations

import dataclasses

import numpy as np

from semsynth.perception.camera import Camera, Pose
from semsynth.perception.walls import wall_mask
from semsynth.pipeline import Pipeline
from semsynth.sim import SENSORS, PlacedMesh, SceneSpec, render
from semsynth.sim import primitives as prim

CAM = Camera.preset("kinect2")
POSE = Pose(1.2, 15.0, 0.0)


def _frame(objects, sensor="kinect2"):
    scene = SceneSpec(objects=[PlacedMesh(m, "box") for m in objects], floor=prim.floor_with_hole((-5, 5, -1, 8), None))
    return render(scene, CAM, POSE, noise=True, seed=4, sensor=SENSORS[sensor]())


def _home(res, frame, k: int) -> int:
    """The segment that holds most of instance k's pixels (-1: none)."""
    seg = res.segmentation.labels[frame.instance == k]
    seg = seg[seg >= 0]
    return int(np.bincount(seg).argmax()) if seg.size else -1


def _mask(frame):
    res = Pipeline(camera=CAM, classifier=None).run(frame.depth)
    pts = res.ground.pose.to_ground(CAM.backproject(res.depth))
    return res, wall_mask(pts, res.ground.occupied() & np.isfinite(pts[..., 1]))


def test_a_sofa_against_the_wall_is_not_the_wall():
    """The wall is found (nothing behind it) and the sofa against it is not wall, and both
    come out as segments of their own. (The rendered sofa's box does not join the wall in
    the segmentation even without the wall mask; the real frame where it did,
    kv2_esanet_livingroom, is checked in test_real_frames.)"""
    wall = prim.box_between((-2.5, 0.0, 3.0), (2.5, 2.6, 3.1))
    sofa = prim.box_between((-1.0, 0.0, 2.15), (0.6, 0.85, 3.0))  # its back touches the wall
    frame = _frame([wall, sofa])
    res, m = _mask(frame)
    assert m[frame.instance == 0].mean() > 0.8
    assert m[frame.instance == 1].mean() < 0.1  # the back's last WALL_BAND_M at most
    assert _home(res, frame, 1) >= 0 and _home(res, frame, 0) != _home(res, frame, 1)


def test_a_cupboard_before_a_visible_wall_is_no_wall():
    wall = prim.box_between((-2.5, 0.0, 3.6), (2.5, 2.6, 3.7))
    cupboard = prim.box_between((-0.6, 0.0, 2.4), (0.6, 2.0, 2.9))
    frame = _frame([wall, cupboard])
    _, m = _mask(frame)
    assert m[frame.instance == 0].mean() > 0.8
    assert m[frame.instance == 1].mean() < 0.05


def test_the_kinect2_lounge_is_no_longer_one_segment():
    """Regression check at measured values (real frame kv2_esanet_livingroom: sofa in a room
    corner, a coffee table, bare walls; before the wall mask and the measured floor band it was
    one segment over the whole frame): the sofa and the table are segments of their own."""
    import json
    from pathlib import Path

    import pytest

    root = Path(__file__).resolve().parents[2] / "shared" / "data" / "real" / "kv2_esanet_livingroom"
    if not root.exists():
        pytest.skip("../shared/data/real not present")
    from semsynth.io.outputs import segment_image

    info = json.loads((root / "frame.json").read_text())
    res = Pipeline(camera=Camera.from_yaml(root / "camera.yaml"), classifier=None).run(root / "depth.png")
    seg = segment_image(res)
    homes = []
    for name in ("corner sofa", "wooden coffee table"):
        x0, y0, x1, y1 = next(o["box"] for o in info["objects"] if o["name"] == name)
        ids, c = np.unique(seg[y0:y1, x0:x1][seg[y0:y1, x0:x1] > 0], return_counts=True)
        homes.append(int(ids[c.argmax()]))
    assert homes[0] != homes[1]
    assert res.segmentation.n_segments >= 4  # measured: walls, sofa, table, TV


def _two_pass(pts, occ, height, params):
    """The walls-apart segmentation as it was first written: each layer segmented over the
    whole frame, the joined image relabelled. segment(apart=) must give exactly this."""
    from semsynth.perception.segment import _relabel, segment

    occ = occ & np.isfinite(pts[..., 1])
    apart = wall_mask(pts, occ) & occ
    rest = segment(pts, occ & ~apart, "fast", params, height)
    own = segment(pts, apart, "fast", params, height)
    both = np.where(own.labels >= 0, own.labels + rest.n_segments, rest.labels)
    return apart, _relabel(both, 1)


def test_walls_apart_in_one_pass_is_the_two_pass_segmentation(real_depth_path):
    """Speed (#11 item 8) without a changed output: the wall layer cut to its box and the
    layers joined by their sizes give the same labels, sizes and wall segments."""
    from semsynth.io.depthio import load_depth
    from semsynth.perception.segment import segment
    from semsynth.pipeline import _wall_segments
    from semsynth.sim import make_scene

    frames = [(Camera.preset("kinect1"), load_depth(real_depth_path, Camera.preset("kinect1")))]
    for seed, kind in ((1, "room"), (2, "furniture")):
        scene = make_scene(seed=seed, kind=kind)
        frames.append((Camera.preset("kinect1"), render(scene, Camera.preset("kinect1"), scene.pose,
                                                         noise=True, seed=seed).depth))
    frames.append((CAM, _frame([prim.box_between((-2.5, 0.0, 3.0), (2.5, 2.6, 3.1)),
                                prim.box_between((-1.0, 0.0, 2.15), (0.6, 0.85, 3.0))]).depth))
    n_walls = 0
    for cam, depth in frames:
        pipe = Pipeline(camera=cam, classifier=None)
        res = pipe.run(depth)
        pts = res.ground.pose.to_ground(cam.backproject(res.depth))
        occ = res.ground.occupied()
        two = dataclasses.replace(pipe.segment_params, apart_layer=False)
        apart, (want, k, sizes) = _two_pass(pts, occ, res.ground.pose.height_m, two)
        got = segment(pts, occ, "fast", two, res.ground.pose.height_m, apart=apart)
        np.testing.assert_array_equal(got.labels, want)
        assert got.n_segments == k
        np.testing.assert_array_equal(got.sizes, sizes)
        assert set(got.apart_ids) == _wall_segments(got, apart)
        n_walls += len(got.apart_ids)
    assert n_walls >= 2  # the check saw wall segments, not only frames without walls


def test_walls_as_a_layer_of_one_pass(real_depth_path):
    """The default (SegmentParams.apart_layer): one pass, the blocks mostly on a wall a layer
    of their own. No segment mixes the layers, the wall segments are those mostly on the
    wall, and the segmentation is the two-pass one but for the blocks along the wall's edge."""
    from semsynth.io.depthio import load_depth
    from semsynth.perception.segment import agreement, segment
    from semsynth.pipeline import _wall_segments

    cam = Camera.preset("kinect1")
    pipe = Pipeline(camera=cam, classifier=None)
    res = pipe.run(load_depth(real_depth_path, cam))
    pts = res.ground.pose.to_ground(cam.backproject(res.depth))
    occ = res.ground.occupied() & np.isfinite(pts[..., 1])
    apart = wall_mask(pts, occ, floor=res.ground.mask) & occ
    assert pipe.segment_params.apart_layer
    got = segment(pts, occ, "fast", pipe.segment_params, res.ground.pose.height_m, apart=apart)
    two = segment(pts, occ, "fast", dataclasses.replace(pipe.segment_params, apart_layer=False),
                  res.ground.pose.height_m, apart=apart)
    assert got.apart_ids and set(got.apart_ids) == _wall_segments(got, apart)
    lab = got.labels
    on_wall = np.isin(lab, got.apart_ids)
    assert apart[on_wall].mean() > 0.9 and apart[(lab >= 0) & ~on_wall].mean() < 0.1
    # measured 0.930 here (the lowest of the 8 frames with walls among the real ones and
    # benchmarks/pipeline.py's 20 rendered ones; median 0.985): a block half on the wall
    # goes to the wall whole, and a piece of the segment beside it may come off
    assert agreement(two.labels, got.labels).ari > 0.9


def test_a_wardrobe_with_no_wall_in_range_behind_it_is_no_wall():
    """A wardrobe's front with the room's wall beyond the 4 m range: nothing occupied lies
    behind it, but the floor runs on past it on both sides (MAX_FLOOR_BEYOND); a room wall
    has no floor behind it. Without the floor the front passes for a wall."""
    wardrobe = prim.box_between((-0.7, 0.0, 2.4), (0.7, 2.1, 3.0))
    frame = _frame([wardrobe])
    res = Pipeline(camera=CAM, classifier=None).run(frame.depth)
    pts = res.ground.pose.to_ground(CAM.backproject(res.depth))
    occ = res.ground.occupied() & np.isfinite(pts[..., 1])
    front = frame.instance == 0
    assert wall_mask(pts, occ)[front].mean() > 0.5  # the old test alone: a wall
    assert wall_mask(pts, occ, floor=res.ground.mask)[front].mean() < 0.05


def test_a_wall_with_the_floor_before_it_stays_a_wall():
    """The floor test must keep a room wall: the floor ends at its foot."""
    wall = prim.box_between((-2.5, 0.0, 3.0), (2.5, 2.6, 3.1))
    frame = _frame([wall])
    res = Pipeline(camera=CAM, classifier=None).run(frame.depth)
    pts = res.ground.pose.to_ground(CAM.backproject(res.depth))
    occ = res.ground.occupied() & np.isfinite(pts[..., 1])
    assert wall_mask(pts, occ, floor=res.ground.mask)[frame.instance == 0].mean() > 0.8


def _plain_wall_mask(points_g, occupied, seed=0, floor=None):
    """wall_mask as it was written first (interleaved gathers, strided channels): the
    reference the faster one must match bit for bit."""
    from semsynth.perception import walls as w

    mask = np.zeros(occupied.shape, dtype=bool)
    s = w.SUB_STEP
    sub = points_g[::s, ::s][occupied[::s, ::s]]
    high = sub[sub[:, 1] > w.MIN_WALL_Y_M][:, [0, 2]].astype(np.float64)
    if len(high) < w.MIN_WALL_POINTS // (s * s):
        return mask
    rng = np.random.default_rng(seed)
    if len(high) > w.MAX_SAMPLE:
        high = high[rng.choice(len(high), w.MAX_SAMPLE, replace=False)]
    xz_s = sub[:, [0, 2]].astype(np.float64)
    xz_f = None
    if floor is not None:
        sub_floor = floor[::s, ::s] & np.isfinite(points_g[::s, ::s, 0])
        if sub_floor.any():
            xz_f = points_g[::s, ::s][sub_floor][:, [0, 2]].astype(np.float64)
    for n, c in w._lines(high, rng, w.MIN_WALL_POINTS // (s * s)):
        if c < 0:
            n, c = -n, -c
        if np.mean(xz_s @ n - c > w.WALL_BAND_M) > w.MAX_BEYOND:
            continue
        if xz_f is not None and np.mean(xz_f @ n - c > w.WALL_BAND_M) > w.MAX_FLOOR_BEYOND:
            continue
        with np.errstate(invalid="ignore"):
            d = np.abs(points_g[..., 0] * np.float32(n[0]) + points_g[..., 2] * np.float32(n[1]) - np.float32(c))
        mask |= d <= np.float32(w.WALL_BAND_M)
    return mask & occupied


def test_wall_mask_is_the_plain_one(real_depth_path):
    """Speed (#11 item 8) without a changed output: contiguous planes instead of interleaved
    gathers give the same mask, with and without the floor test."""
    from semsynth.io.depthio import load_depth

    k1 = Camera.preset("kinect1")
    frames = [(k1, load_depth(real_depth_path, k1)),
              (CAM, _frame([prim.box_between((-2.5, 0.0, 3.0), (2.5, 2.6, 3.1)),
                            prim.box_between((-1.0, 0.0, 2.15), (0.6, 0.85, 3.0))]).depth)]
    walls = 0
    for cam, depth in frames:
        res = Pipeline(camera=cam, classifier=None).run(depth)
        pts = res.ground.pose.to_ground(cam.backproject(res.depth))
        occ = res.ground.occupied() & np.isfinite(pts[..., 1])
        for floor in (res.ground.mask, None):
            got = wall_mask(pts, occ, floor=floor)
            np.testing.assert_array_equal(got, _plain_wall_mask(pts, occ, floor=floor))
            walls += int(got.sum())
    assert walls > 0  # the frames hold walls: the lines' pass was compared, not only empty masks


def test_the_wall_band_is_the_line_distance_of_every_pixel():
    # the band (one cv2.transform pass a line) is |x n0 + z n1 - c| <= WALL_BAND_M on every
    # occupied pixel at any height: a wall at z = 3 m (its high pixels on the line), low
    # pixels in front of and behind it at known distances
    from semsynth.perception import walls

    rng = np.random.default_rng(4)
    h, w = 60, 80
    pts = np.empty((h, w, 3), np.float32)
    pts[..., 0] = rng.uniform(-2, 2, (h, w))
    pts[..., 1] = rng.uniform(1.6, 2.4, (h, w))
    pts[..., 2] = 3.0
    low = rng.random((h, w)) < 0.3
    off = rng.choice([-0.1, -0.04, 0.0, 0.04], size=(h, w)).astype(np.float32)
    pts[low, 1] = 0.5
    pts[low, 2] = 3.0 + off[low]
    pts[rng.random((h, w)) < 0.05] = np.nan
    occ = np.isfinite(pts[..., 1])
    mask = wall_mask(pts, occ)
    near = occ & low & (np.abs(off) < walls.WALL_BAND_M)
    assert near.any() and mask[near].all()
    assert not mask[occ & low & (np.abs(off) > walls.WALL_BAND_M)].any()
    assert mask[occ & ~low].all() and not mask[~occ].any()

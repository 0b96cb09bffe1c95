"""Whole objects (#11): pieces of one object joined in top view, floor remnants dropped,
neighbours kept apart."""

from __future__ import annotations

import math

import numpy as np
import trimesh

from semsynth.perception.camera import Camera, Pose
from semsynth.pipeline import Pipeline
from semsynth.sim import PlacedMesh, SceneSpec, render
from semsynth.sim import primitives as prim
from semsynth.sim.scene import _table_like

CAM = Camera.preset("kinect1")
POSE = Pose(1.2, 20.0, 0.0)


def _segments_on(result, frame, k: int) -> int:
    """How many scene segments have instance k as their majority truth."""
    n = 0
    for s in result.scene["segments"]:
        inst = frame.instance[result.segmentation.labels == s["id"]]
        ids, c = np.unique(inst, return_counts=True)
        n += int(ids[c.argmax()] == k)
    return n


def _run(objects, merge=True):
    scene = SceneSpec(objects=[PlacedMesh(m, "box") for m in objects],
                      floor=prim.floor_with_hole((-5, 5, -1, 8), None))
    frame = render(scene, CAM, POSE, noise=True, seed=3)
    return frame, Pipeline(camera=CAM, classifier=None, merge=merge).run(frame.depth)


def test_a_tables_legs_join_its_top():
    table = _table_like(0.0, 2.2, math.radians(10))
    frame, apart = _run([table], merge=False)
    frame, whole = _run([table])
    assert _segments_on(apart, frame, 0) > 1  # the segmentation alone leaves the legs apart
    assert _segments_on(whole, frame, 0) == 1


def test_a_toilets_tank_joins_its_bowl():
    bowl = prim.box_between((-0.19, 0.0, 2.0), (0.19, 0.40, 2.5))
    tank = prim.box_between((-0.2, 0.0, 2.5), (0.2, 0.78, 2.66))
    frame, whole = _run([trimesh.util.concatenate([bowl, tank])])
    assert _segments_on(whole, frame, 0) == 1


def test_a_chair_under_a_desk_keeps_its_own_segment():
    desk = prim.box_between((-0.8, 0.72, 2.2), (0.8, 0.76, 3.0))
    seat = prim.box_between((-0.22, 0.42, 1.95), (0.22, 0.46, 2.4))  # half under the top
    post = prim.box_between((-0.03, 0.0, 2.15), (0.03, 0.42, 2.21))
    frame, res = _run([desk, trimesh.util.concatenate([seat, post])])
    assert _segments_on(res, frame, 0) >= 1 and _segments_on(res, frame, 1) >= 1


def test_a_trestle_tables_base_joins_its_top():
    """Nested under a top (merge.NESTED): a trestle table's base, two posts and a stretcher
    set well in under its top, is one piece too large to be a tiny part (0.13 m^2, over
    SMALL_AREA_M2) and too small to be like-sized; wholly under the level top, it joins."""
    w, d, h = 1.8, 1.0, 0.74
    top = prim.box_between((-w / 2, h - 0.04, 2.4 - d / 2), (w / 2, h, 2.4 + d / 2))
    posts = [prim.box_between((sx * 0.5 - 0.025, 0.0, 2.375), (sx * 0.5 + 0.025, h - 0.04, 2.425)) for sx in (-1, 1)]
    stretcher = prim.box_between((-0.5, 0.10, 2.38), (0.5, 0.15, 2.42))
    table = trimesh.util.concatenate([top, *posts, stretcher])
    frame, apart = _run([table], merge=False)
    frame, whole = _run([table])
    assert _segments_on(apart, frame, 0) == 2  # the top and its base
    assert _segments_on(whole, frame, 0) == 1


def test_a_stool_wholly_under_a_top_keeps_its_own_segment():
    """Nested under a top but with a level surface of its own (its seat: merge.LEVEL_SHARE),
    a stool pushed under a desk's top is an object, not what holds the top up."""
    desk = prim.box_between((-0.8, 0.72, 2.2), (0.8, 0.76, 3.0))
    seat = prim.box_between((-0.22, 0.42, 2.3), (0.22, 0.46, 2.74))  # all of it under the top
    post = prim.box_between((-0.03, 0.0, 2.49), (0.03, 0.42, 2.55))
    frame, res = _run([desk, trimesh.util.concatenate([seat, post])])
    assert _segments_on(res, frame, 0) == 1 and _segments_on(res, frame, 1) == 1


def test_floor_remnants_are_not_objects():
    mat = prim.box_between((-0.5, 0.0, 2.0), (0.5, 0.03, 2.6))  # 3 cm: a rug, floor to the finger
    box = prim.box_between((0.6, 0.0, 2.2), (1.0, 0.5, 2.6))
    frame, res = _run([mat, box])
    assert _segments_on(res, frame, 0) == 0
    assert all(s["height_m"] >= 0.05 or s["centroid_m"][1] < 0 for s in res.scene["segments"])
    assert _segments_on(res, frame, 1) == 1


def test_a_small_thing_at_the_foot_of_a_tall_face_keeps_its_own_segment():
    """Near is no evidence: a stool-sized box on the floor at the foot of a cabinet that hangs
    0.45 m above the floor (its front face, not a top, lies over the box in top view) is an
    object of its own. (The adjacency rule joined such pieces on the real frames: an ottoman
    into a bed, a chair into a china cabinet.)"""
    cabinet = prim.box_between((-0.5, 0.45, 2.6), (0.5, 1.6, 3.0))
    stool = prim.box_between((-0.06, 0.0, 2.5), (0.06, 0.3, 2.62))
    frame, res = _run([cabinet, stool])
    assert _segments_on(res, frame, 1) == 1
    assert _segments_on(res, frame, 0) >= 1


def _plain_point_to_edges(p, poly):
    """The (m, k, 2) form the per-coordinate one replaces."""
    a = poly.astype(np.float64)
    d = np.concatenate([a[1:], a[:1]]) - a
    rel = p.astype(np.float64)[:, None, :] - a[None, :, :]
    t = np.clip((rel * d).sum(axis=2) / np.maximum((d * d).sum(axis=1), 1e-18), 0.0, 1.0)
    return float(np.sqrt(((rel - t[..., None] * d) ** 2).sum(axis=2).min()))


def test_the_gap_tests_are_the_plain_ones():
    """Speed (#11 item 8): the hulls' made-once edges and the box gaps of every pair at once
    give the pair-by-pair numbers bit for bit (they order the candidates a piece joins)."""
    import cv2

    from semsynth.perception.merge import _box_gaps, _distance, _overlap, _pair_distances, _Poly

    rng = np.random.default_rng(3)
    hulls = []
    for _ in range(40):
        c, r = rng.uniform(-2, 2, 2), rng.uniform(0.05, 0.6)
        pts = (c + r * rng.normal(size=(30, 2))).astype(np.float32)
        hulls.append(cv2.convexHull(pts).reshape(-1, 2))
    boxes = np.array([(*h.min(axis=0), *h.max(axis=0)) for h in hulls], dtype=np.float32)
    gaps = _box_gaps(boxes)
    touching = 0
    for i, a in enumerate(hulls):
        for j, b in enumerate(hulls):
            gx = max(boxes[i, 0] - boxes[j, 2], boxes[j, 0] - boxes[i, 2], 0.0)
            gz = max(boxes[i, 1] - boxes[j, 3], boxes[j, 1] - boxes[i, 3], 0.0)
            assert float(gaps[i, j]) == float(np.hypot(gx, gz))
            want = 0.0 if _overlap(a, b) > 0 else min(_plain_point_to_edges(a, b), _plain_point_to_edges(b, a))
            got = _distance(_Poly.of(a), _Poly.of(b))
            assert got == want
            touching += 0.0 < got < 0.05
    assert touching > 0  # pairs in the range the merge reads exactly (a gap under TOUCH_M)
    # every pair at once (merge_pieces): the same gaps bit for bit, degenerate hulls included
    hulls += [hulls[0][:1], hulls[1][:2], np.zeros((0, 2), np.float32)]
    polys = [_Poly.of(h) for h in hulls]
    pairs = [(a, b) for a in range(len(hulls)) for b in range(len(hulls))]
    got = _pair_distances(polys, np.array([a for a, _ in pairs]), np.array([b for _, b in pairs]),
                          np.array([_overlap(hulls[a], hulls[b]) for a, b in pairs]))
    assert [float(g) for g in got] == [_distance(polys[a], polys[b]) for a, b in pairs]


def test_relabel_is_the_plain_lookup():
    """Speed (#11 item 8): the byte table lookup gives numpy's labels, at both sizes."""
    from semsynth.perception.merge import relabel

    rng = np.random.default_rng(8)
    for n in (1, 11, 254, 255, 400):
        labels = rng.integers(-1, n, (48, 64)).astype(np.int32)
        new_id = rng.integers(-1, n, n).astype(np.int64)
        got = relabel(labels, new_id)
        assert got.dtype == np.int32 and got.shape == labels.shape
        np.testing.assert_array_equal(got, np.where(labels >= 0, new_id[labels], -1))


def test_in_keys_is_isin():
    """Speed (#11 item 8): the range-filtered binary search of _part_of is np.isin."""
    from semsynth.perception.merge import _in_keys

    rng = np.random.default_rng(5)
    for _ in range(300):
        x = rng.integers(-100, 100, rng.integers(0, 3000)) * 1_000_003 + rng.integers(-40, 40)
        keys = np.unique(rng.choice(x, rng.integers(0, 30))) if len(x) else np.zeros(0, np.int64)
        if rng.random() < 0.3:  # keys no point has
            keys = np.unique(np.concatenate([keys, rng.integers(-10**9, 10**9, 5)]))
        np.testing.assert_array_equal(_in_keys(x, keys), np.isin(x, keys))


def _piece(i: int, z0: float, z1: float, y0: float, y1: float, n: int = 100, x: float = 0.0):
    """A box-shaped piece's features: footprint x in +-0.4 m about ``x``, z0-z1 ahead, y0-y1 up."""
    from semsynth.perception.features import SegmentFeatures

    foot = np.array([[x - 0.4, z0], [x + 0.4, z0], [x + 0.4, z1], [x - 0.4, z1]])
    pts = np.column_stack([np.full(n, x), np.linspace(y0, y1, n), np.linspace(z0, z1, n)])
    return SegmentFeatures(i, n, y1, y0, 0.8 * (z1 - z0), foot, np.array([x, (y0 + y1) / 2, (z0 + z1) / 2]),
                           1, 1, pts)


def test_a_flights_upper_steps_join_it_one_step_at_a_time():
    """absorb_into_flights: a chain of steps, each beyond the last and starting above its
    foot within FLIGHT_GAP_M, joins the flight; a piece not offered (labelled), one nearer
    than the flight, and one beside it at floor level stay; ids renumbered by size."""
    from semsynth.perception.merge import FLIGHT_GAP_M, absorb_into_flights
    from semsynth.perception.segment import Segmentation

    flight = _piece(0, 2.0, 2.6, 0.0, 0.7, n=400)
    step2 = _piece(1, 2.6 + FLIGHT_GAP_M / 2, 3.0, 0.75, 1.1, n=150)  # beyond the flight
    step3 = _piece(2, 3.0 + FLIGHT_GAP_M / 2, 3.4, 1.15, 1.4, n=120)  # beyond step2, not near the flight
    chair = _piece(3, 3.0 + FLIGHT_GAP_M / 2, 3.4, 1.15, 1.5, n=300, x=0.9)  # beyond too, but labelled
    near = _piece(4, 1.2, 1.8, 0.2, 0.5, n=90)  # nearer than the flight
    box = _piece(5, 2.0, 2.4, 0.0, 0.3, n=80, x=-0.9)  # beside it, on the floor
    segs = [flight, step2, step3, chair, near, box]
    labels = np.repeat(np.arange(6, dtype=np.int32), 10).reshape(6, 10)
    seg = Segmentation(labels, "fast", 6, np.array([s.n_points for s in segs]))
    res = absorb_into_flights(seg, segs, flights={0}, candidates={1, 2, 4, 5})
    assert res is not None and res.merged == 2
    assert res.new_id[0] == res.new_id[1] == res.new_id[2] == 0  # the flight, largest, whole
    assert len({int(res.new_id[i]) for i in (0, 3, 4, 5)}) == 4
    whole = res.segments[0]
    assert whole.n_points == 670 and whole.min_y_m == 0.0 and whole.height_m > 1.1  # step2's top
    assert res.segmentation.n_segments == 4 and (res.segmentation.labels[:3] == 0).all()
    assert [s.id for s in res.segments] == [0, 1, 2, 3] and res.segments[1].n_points == 300
    assert absorb_into_flights(seg, segs, flights=set(), candidates={1, 2}) is None
    assert absorb_into_flights(seg, segs, flights={0}, candidates={4, 5}) is None
    # in front of the flight, on the floor: one riser high, its first step; a box is not
    first = _piece(6, 1.85, 2.0 - FLIGHT_GAP_M / 2, 0.0, 0.16, n=60)
    crate = _piece(7, 1.85, 2.0 - FLIGHT_GAP_M / 2, 0.0, 0.40, n=60, x=0.3)
    segs2 = [flight, first, crate]
    seg2 = Segmentation(np.repeat(np.array([0, 6, 7], dtype=np.int32), 4).reshape(3, 4), "fast", 8,
                        np.array([400, 0, 0, 0, 0, 0, 60, 60]))
    res2 = absorb_into_flights(seg2, segs2, flights={0}, candidates={6, 7})
    assert res2 is not None and res2.new_id[6] == res2.new_id[0] != res2.new_id[7]


def test_pieces_given_with_a_flight_join_it_outright():
    """absorb_into_flights' ``pieces``: a piece whose treads make a flight's with its own
    joins it though it lies neither beyond it nor is one riser high (a first step seen with
    the stringers' feet: 0.65 m high, nearer); a flight given as a piece brings its members
    along; a piece offered nowhere stays."""
    from semsynth.perception.merge import FLIGHT_GAP_M, absorb_into_flights
    from semsynth.perception.segment import Segmentation

    upper = _piece(0, 2.3, 2.9, 0.3, 1.0, n=400)
    foot = _piece(1, 1.9, 2.4, 0.0, 0.65, n=420)  # nearer, on the floor, too tall for a first step
    step = _piece(2, 2.9 + FLIGHT_GAP_M / 2, 3.3, 1.05, 1.3, n=100)  # beyond upper: joins by _beyond
    other = _piece(3, 1.9, 2.4, 0.0, 0.65, n=90, x=1.2)  # beside, unlabelled, not given
    segs = [upper, foot, step, other]
    seg = Segmentation(np.repeat(np.arange(4, dtype=np.int32), 5).reshape(4, 5), "fast", 4,
                       np.array([s.n_points for s in segs]))
    assert absorb_into_flights(seg, segs, flights={0}, candidates={1, 3}) is None  # no rule joins foot
    res = absorb_into_flights(seg, segs, flights={0}, candidates={2, 3}, pieces={0: (1,)})
    assert res is not None and res.merged == 2
    assert res.new_id[0] == res.new_id[1] == res.new_id[2] == 0 != res.new_id[3]
    # both labelled flights (the foot a flight of its own): one segment
    res2 = absorb_into_flights(seg, segs, flights={0, 1}, candidates={3}, pieces={0: (1,)})
    assert res2 is not None and res2.new_id[0] == res2.new_id[1] != res2.new_id[3]


def test_a_realsense_flight_in_pieces_is_drawn_whole():
    """Rendered room 970020 (RealSense, 2-4 m): the network is sure of the flight's first
    steps, the noise blurs the treads above them, and the segmentation leaves the upper
    steps as five unlabelled pieces; after classification they join the flight."""
    from conftest import benchmark_module

    _, _, cam, frame, _ = benchmark_module("real_frames").rendered_room(20, 970_000)
    k = next(i for i, o in enumerate(frame.objects) if o.kind == "stairs_up")
    for merge, pieces in ((False, None), (True, 1)):
        res = Pipeline(camera=cam, merge=merge).run(frame.depth)
        on = [s for s in res.scene["segments"]
              if (frame.instance[res.segmentation.labels == s["id"]] == k).mean() > 0.5]
        if pieces is None:
            assert len(on) >= 3
        else:
            assert len(on) == pieces and on[0]["label"] == "stairs_up"


def _pieces(*clouds: np.ndarray):
    """A Segmentation and features of point clouds (N_k, 3), one segment each, in order
    (the largest first, as segment() numbers them): one row of pixels per cloud."""
    from semsynth.perception.features import compute_features
    from semsynth.perception.segment import Segmentation

    w = max(len(c) for c in clouds)
    pts = np.full((len(clouds), w, 3), np.nan, dtype=np.float32)
    labels = np.full((len(clouds), w), -1, dtype=np.int32)
    for k, c in enumerate(clouds):
        pts[k, : len(c)] = c
        labels[k, : len(c)] = k
    seg = Segmentation(labels, "test", len(clouds), np.array([len(c) for c in clouds]))
    return seg, compute_features(pts, seg)


def _box_cloud(lo, hi, step=0.02) -> np.ndarray:
    """Points on a box's front face (the camera's side, least z) and top."""
    xs = np.arange(lo[0], hi[0] + 1e-9, step)
    front = np.array([(x, y, lo[2]) for x in xs for y in np.arange(lo[1], hi[1] + 1e-9, step)])
    top = np.array([(x, hi[1], z) for x in xs for z in np.arange(lo[2], hi[2] + 1e-9, step)])
    return np.concatenate([front, top]).astype(np.float32)


def test_a_flat_board_on_a_cabinets_top_joins_it_and_one_half_off_does_not():
    """On a top (merge._on_top): a flat piece (not a tiny upright part) lying within another's
    footprint on its top, a bookshelf's crown board seen apart from its body, joins it; the
    same board lying half beyond the body is no part of it."""
    from semsynth.perception.merge import FRAGMENT_PX, merge_pieces

    body = _box_cloud((-0.4, 0.0, 2.0), (0.4, 1.2, 2.4))
    for x0, joins in ((-0.15, True), (0.25, False)):
        # 1 cm apart: a segment of segment()'s min_pixels or more (fewer by a larger piece is
        # a fragment, dropped: merge.FRAGMENT_PX)
        board = _box_cloud((x0, 1.22, 2.05), (x0 + 0.3, 1.25, 2.25), step=0.01)
        assert len(board) >= FRAGMENT_PX
        seg, feats = _pieces(body, board)
        res = merge_pieces(seg, feats)
        assert (res is not None and res.merged == 1) is joins


def test_a_hutch_touching_a_dressers_top_joins_it_and_a_box_beside_it_does_not():
    """Like-sized pieces that touch in top view join when one stands on the other (merge.
    _stands_on: a hutch on a dresser, its hull mostly behind the dresser's, under
    MIN_OVERLAP); a like-sized box touching the dresser's side on the floor is an object of
    its own."""
    from semsynth.perception.merge import merge_pieces

    dresser = _box_cloud((-0.5, 0.0, 2.0), (0.5, 0.9, 2.45))
    hutch = _box_cloud((-0.45, 0.92, 2.44), (0.45, 1.6, 2.64))
    box = _box_cloud((0.52, 0.0, 2.0), (1.0, 0.8, 2.45))
    for other, joins in ((hutch, True), (box, False)):
        seg, feats = _pieces(dresser, other)
        res = merge_pieces(seg, feats)
        assert (res is not None and res.merged == 1) is joins


def test_a_fragment_by_a_larger_piece_is_dropped_and_one_standing_apart_is_kept():
    """A piece under segment()'s min_pixels (kept there for its surface, far away) within
    FRAGMENT_GAP_M of a larger piece is a fragment of it, dropped as the pixel minimum drops
    it; one farther from every larger piece is an object of its own (a stool at 3.5 m)."""
    from semsynth.perception.merge import FRAGMENT_GAP_M, FRAGMENT_PX, merge_pieces

    table = _box_cloud((-0.4, 0.0, 3.4), (0.4, 0.75, 4.0))
    for gap, dropped in ((0.1, True), (FRAGMENT_GAP_M + 0.1, False)):
        x0 = 0.4 + gap
        stool = _box_cloud((x0, 0.0, 3.5), (x0 + 0.3, 0.45, 3.8), step=0.03)
        assert len(stool) < FRAGMENT_PX < len(table)
        seg, feats = _pieces(table, stool)
        res = merge_pieces(seg, feats)
        if dropped:
            assert res is not None and res.dropped == 1 and res.merged == 0 and list(res.new_id) == [0, -1]
        else:
            assert res is None  # nothing joined, nothing dropped

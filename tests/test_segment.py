"""Segmentation: object recall on semsynth.sim truth, DBSCAN vs fast agreement, edge cases."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sklearn.metrics import adjusted_rand_score

from semsynth.errors import InputError
from semsynth.perception import ground, segment
from semsynth.perception.camera import Camera, Pose
from semsynth.sim import make_scene, render

CAM = Camera.preset("kinect1")
POSES = [Pose(0.9, 0.0, 0.0), Pose(1.2, 20.0, 5.0), Pose(1.5, 45.0, 10.0), Pose(1.3, 30.0, -10.0)]


@functools.cache
def staged(kind: str, seed: int, pose: Pose, noise: bool = True):
    """A sim frame through ground detection: (frame, ground result, ground-frame points)."""
    fr = render(make_scene(seed, kind=kind), CAM, pose, noise=noise, seed=seed)
    pts = CAM.backproject(fr.depth)
    g = ground.detect_ground(pts, CAM)
    assert g.found
    return fr, g, g.pose.to_ground(pts)


def recall_counts(fr, g, seg) -> tuple[int, int]:
    """Objects (no walls) with >= 1,000 visible occupied pixels, and those found: one
    segment overlaps the object's pixels with IoU >= 0.5."""
    occ = g.occupied()
    found = total = 0
    for o in fr.objects:
        om = (fr.instance == o.index) & occ
        if o.kind == "wall" or om.sum() < 1000:
            continue
        total += 1
        lab = seg.labels[om]
        lab = lab[lab >= 0]
        if lab.size:
            sm = seg.labels == np.bincount(lab).argmax()
            found += (sm & om).sum() / (sm | om).sum() >= 0.5
    return int(found), total


SEEDS = range(4)


@pytest.mark.parametrize("kind", ["room", "furniture"])
def test_fast_object_recall_on_sim(kind):
    found = total = 0
    for seed in SEEDS:
        for pose in POSES:
            fr, g, pg = staged(kind, seed, pose)
            f, t = recall_counts(fr, g, segment.segment(pg, g.occupied()))
            found, total = found + f, total + t
    # measured here (4 seeds x 4 poses): room 45/45, furniture 42/45. The three misses are
    # chairs and stools seen at 45 deg pitch with their seat above the image: only separate
    # legs show, which no method joins (DBSCAN neither: the legs are > 5 cm apart).
    assert total == 45
    assert found >= (42 if kind == "furniture" else 45), (found, total)


def test_fast_object_recall_over_both_kinds_is_at_least_095():
    found = total = 0
    for kind in ("room", "furniture"):
        for seed in SEEDS:
            for pose in POSES:
                fr, g, pg = staged(kind, seed, pose)
                f, t = recall_counts(fr, g, segment.segment(pg, g.occupied()))
                found, total = found + f, total + t
    assert found / total >= 0.95


# DBSCAN costs ~0.5-2 s a frame here, so the test runs one frame per seed, each seed at
# another pose (the same noisy frames the recall tests use), not all 16.
@pytest.mark.parametrize("seed", SEEDS)
def test_dbscan_and_fast_agree_on_sim_rooms(seed):
    pose = POSES[seed % len(POSES)]
    fr, g, pg = staged("room", seed, pose)
    fast = segment.segment(pg, g.occupied(), method="fast")
    db = segment.segment(pg, g.occupied(), method="dbscan")
    assert fast.method == "fast" and db.method == "dbscan"
    sizes = np.bincount(fast.labels.ravel() + 1)[1:]
    assert sizes.size == fast.n_segments and (np.diff(sizes) <= 0).all()
    params = segment.SegmentParams()
    assert (sizes >= params.min_far_pixels).all()
    for k in np.nonzero(sizes < params.min_pixels)[0]:  # kept for their surface: far away
        xz = pg[fast.labels == k][:, [0, 2]]
        surface = float(np.sum(xz[:, 0] ** 2 + xz[:, 1] ** 2)) / params.focal_px**2
        assert surface >= 0.95 * params.min_area_m2, (k, sizes[k], surface)  # blocks' means, not pixels
    agree = segment.agreement(db.labels, fast.labels)
    # Measured here on all 16 noisy room frames (4 seeds x 4 poses): ARI where both label a
    # pixel median 1.000, worst 0.983; matched IoU median 0.991, worst 0.894; plain ARI
    # median 0.992, worst 0.820 over frames with two or more segments. Plain ARI is lower
    # where DBSCAN leaves a box top seen at a grazing angle as noise (sparse points) and the
    # fast method keeps it; with a single segment it is 0 whatever the overlap (seed 2 at
    # 45 deg: one object, matched IoU 1.0), so it is checked only where it means something.
    assert agree.ari_both >= 0.98 and agree.matched_iou >= 0.89, agree
    if db.n_segments >= 2 and fast.n_segments >= 2:
        assert agree.ari >= 0.82, agree
    f_found, total = recall_counts(fr, g, fast)
    d_found, _ = recall_counts(fr, g, db)
    assert total > 0 and f_found == total and d_found == total


def test_dbscan_parameters_are_the_authors():
    p = segment.SegmentParams()
    assert (p.eps_m, p.min_samples, p.voxel_m) == (0.05, 60, 0.01)


def _boxes_cloud(gap_m: float, h: int = 120, w: int = 160):
    """Two fronto-parallel walls of points side by side, the right one gap_m farther."""
    pts = np.full((h, w, 3), np.nan, dtype=np.float32)
    u = (np.arange(w) - w / 2) / 150.0
    v = (h / 2 - np.arange(h)) / 150.0
    z = np.where(np.arange(w) < w // 2, 2.0, 2.0 + gap_m)[None, :].repeat(h, 0)
    pts[..., 0] = u[None, :] * z
    pts[..., 1] = 1.0 + v[:, None] * z
    pts[..., 2] = z
    return pts


def test_fast_splits_at_depth_gaps_and_joins_across_dropouts():
    occ = np.ones((120, 160), dtype=bool)
    far = segment.segment(_boxes_cloud(0.30), occ, params=segment.SegmentParams(focal_px=150.0))
    assert far.n_segments == 2
    left, right = far.labels[:, :76], far.labels[:, 84:]
    assert len(np.unique(left)) == 1 and len(np.unique(right)) == 1 and left[0, 0] != right[0, 0]
    near = segment.segment(_boxes_cloud(0.01), occ, params=segment.SegmentParams(focal_px=150.0))
    assert near.n_segments == 1
    # a 3-pixel-wide column of dropouts inside one surface does not cut it
    pts = _boxes_cloud(0.01)
    pts[:, 20:23] = np.nan
    occ2 = np.isfinite(pts[..., 1])
    assert segment.segment(pts, occ2, params=segment.SegmentParams(focal_px=150.0)).n_segments == 1


def test_bridges_over_one_empty_block_do_not_join_the_crossing_pair():
    """Around one empty block: left and right blocks are one surface, top and bottom another
    0.5 m away. Each pair is bridged across the empty block; the two bridges must not meet
    in it (the empty block is no point, so it cannot link what it lies between twice)."""
    b = segment.SegmentParams().block
    pts = np.full((3 * b, 3 * b, 3), np.nan, dtype=np.float32)
    pts[b:2 * b, :b] = (0.00, 0.5, 2.0)  # left
    pts[b:2 * b, 2 * b:] = (0.05, 0.5, 2.0)  # right, 5 cm away: bridged
    pts[:b, b:2 * b] = (0.00, 1.0, 2.0)  # top
    pts[2 * b:, b:2 * b] = (0.05, 1.0, 2.0)  # bottom, 5 cm from top, 0.5 m from left/right
    occ = np.isfinite(pts[..., 1])
    seg = segment.segment(pts, occ, params=segment.SegmentParams(min_pixels=1))
    left, right, top, bottom = seg.labels[b, 0], seg.labels[b, -1], seg.labels[0, b], seg.labels[-1, b]
    assert left == right and top == bottom and left != top and seg.n_segments == 2


def test_small_segments_are_dropped_and_labels_sorted_by_size():
    pts = _boxes_cloud(0.30)
    occ = np.ones((120, 160), dtype=bool)
    occ[:, 80:] = False
    occ[:12, 100:112] = True  # a 144-pixel patch on the far wall
    seg = segment.segment(pts, occ, params=segment.SegmentParams(focal_px=150.0))
    assert seg.n_segments == 1 and (seg.labels[:12, 100:112] == -1).all()
    seg2 = segment.segment(pts, occ, params=segment.SegmentParams(focal_px=150.0, min_pixels=100))
    assert seg2.n_segments == 2
    sizes = [(seg2.labels == k).sum() for k in range(2)]
    assert sizes[0] > sizes[1]
    assert (seg2.labels[~occ] == -1).all()


def test_agreement_values():
    a = np.array([[0, 0, 1, 1], [-1, -1, 2, 2]])
    same = segment.agreement(a, a)
    assert same.ari == pytest.approx(1.0) and same.matched_iou == pytest.approx(1.0)
    assert same.ari_both == pytest.approx(1.0)
    # b leaves half of segments 1 and 2 unlabelled: plain ARI drops (it groups the two
    # halves as "unlabelled"), ARI over the pixels both label does not
    part = np.array([[0, 0, -1, 1], [-1, -1, -1, 2]])
    p = segment.agreement(a, part)
    assert p.ari < 0.9 and p.ari_both == pytest.approx(1.0)
    renamed = np.where(a >= 0, 2 - a, -1)
    assert segment.agreement(a, renamed).ari == pytest.approx(1.0)
    merged = np.where(a >= 0, 0, -1)
    m = segment.agreement(a, merged)
    assert m.ari < 0.5 and m.matched_iou < 1.0
    # the same number sklearn gives on the labelled-by-either pixels
    sel = (a >= 0) | (merged >= 0)
    assert m.ari == pytest.approx(adjusted_rand_score(a[sel], merged[sel]))
    none = np.full_like(a, -1)
    assert segment.agreement(none, none).ari == 1.0
    assert segment.agreement(a, none).matched_iou == 0.0
    with pytest.raises(InputError):
        segment.agreement(a, a[:1])


def test_bad_arguments_raise_input_error():
    pts = _boxes_cloud(0.3)
    with pytest.raises(InputError):
        segment.segment(pts, np.ones((120, 160), bool), method="kmeans")
    with pytest.raises(InputError):
        segment.segment(pts, np.ones((10, 10), bool))
    with pytest.raises(InputError):
        segment.segment(pts[..., :2], np.ones((120, 160), bool))


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    h=st.integers(1, 40),
    w=st.integers(1, 50),
    scale=st.floats(0.001, 10.0),
    nan_frac=st.floats(0.0, 1.0),
    method=st.sampled_from(["fast", "dbscan"]),
)
def test_random_input_never_crashes(seed, h, w, scale, nan_frac, method):
    rng = np.random.default_rng(seed)
    pts = (scale * rng.standard_normal((h, w, 3))).astype(np.float32)
    pts[rng.random((h, w)) < nan_frac] = np.nan
    occ = rng.random((h, w)) < 0.7
    params = segment.SegmentParams(min_pixels=int(rng.integers(1, 50)), min_samples=int(rng.integers(1, 10)))
    seg = segment.segment(pts, occ, method=method, params=params)
    assert seg.labels.shape == (h, w) and seg.labels.dtype == np.int32
    assert seg.labels.min() >= -1 and seg.labels.max() < max(seg.n_segments, 0) + (seg.n_segments == 0)
    valid = occ & np.isfinite(pts[..., 1])
    assert (seg.labels[~valid] == -1).all()
    assert set(np.unique(seg.labels[seg.labels >= 0])) == set(range(seg.n_segments))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 60), st.lists(st.tuples(st.integers(0, 59), st.integers(0, 59)), max_size=80))
def test_join_components_numbers_as_scipy_does(n, edges):
    """The bridges' component join (segment._join_components) is scipy's
    connected_components, numbering included (the segments' order rests on it)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    edges = [(a % n, c % n) for a, c in edges]
    ea = np.array([a for a, _ in edges], dtype=np.int64)
    ec = np.array([c for _, c in edges], dtype=np.int64)
    want_n, want = connected_components(coo_matrix((np.ones(len(edges)), (ea, ec)), shape=(n, n)), directed=False)
    got_n, got = segment._join_components(n, ea, ec)
    assert got_n == want_n and np.array_equal(got, want)


def test_edge_pixels_are_the_plain_per_pixel_ones():
    """Speed (#11 item 8): the depth-edge pixels read block by block from a view are the
    per-pixel gather's (the same pixels, order and float32 distances)."""
    import cv2

    from semsynth.perception.segment import _edge_pixels

    rng = np.random.default_rng(5)
    b, hb, wb = 4, 30, 40
    pp = rng.normal(0.0, 0.2, (hb * b, wb * b, 3)).astype(np.float32)
    pp[:, wb * b // 2:, 2] += np.float32(1.0)  # a depth edge down the middle
    oo = (rng.random((hb * b, wb * b)) > 0.2).astype(np.float32)
    pp *= oo[..., None]
    frac = cv2.resize(oo, (wb, hb), interpolation=cv2.INTER_AREA)
    with np.errstate(invalid="ignore"):
        rep = cv2.resize(pp, (wb, hb), interpolation=cv2.INTER_AREA) / frac[..., None]
    label = rng.integers(-1, 5, (hb, wb)).astype(np.int32)
    bi, bj = np.nonzero(rng.random((hb, wb)) > 0.5)
    (rows, cols), gone = _edge_pixels(pp, oo, rep, label, bi, bj, b, 0.1)
    # the plain version: every pixel of those blocks gathered one by one
    off = np.arange(b)
    rr = np.broadcast_to(bi[:, None, None] * b + off[None, :, None], (bi.size, b, b)).ravel()
    cc = np.broadcast_to(bj[:, None, None] * b + off[None, None, :], (bi.size, b, b)).ravel()
    d2 = ((pp[rr, cc] - np.repeat(rep[bi, bj], b * b, axis=0)) ** 2).sum(axis=1)
    far = (d2 >= np.float32(0.1 ** 2)) & (oo[rr, cc] > 0)
    want_gone = np.repeat(label[bi, bj], b * b)[far]
    assert far.sum() > 100  # the edge put pixels far from their block means
    np.testing.assert_array_equal(rows, rr[far])
    np.testing.assert_array_equal(cols, cc[far])
    np.testing.assert_array_equal(gone, want_gone[want_gone >= 0])


def test_squared_lengths_are_einsums():
    # _sq_norm sums x^2, y^2 and z^2 in einsum's order: the same float32 numbers, NaN kept,
    # on random vectors of every scale and on a rendered room's block means
    from semsynth.perception.segment import _sq_norm

    gen = np.random.default_rng(12)
    v = (gen.standard_normal((200, 300, 3)) * 10.0 ** gen.uniform(-3, 2, (200, 300, 1))).astype(np.float32)
    v[gen.random((200, 300)) < 0.1] = np.nan
    scene = make_scene(seed=5, kind="furniture")
    pts = Camera.preset("kinect1").backproject(render(scene, Camera.preset("kinect1"), scene.pose, seed=5).depth)
    rep = pts[::4, ::4]
    for d in (v, v[:, 1:] - v[:, :-1], rep[1:] - rep[:-1], rep[0]):
        want = np.einsum("ijk,ijk->ij" if d.ndim == 3 else "ij,ij->i", d, d)  # as _fast_blocks had it
        np.testing.assert_array_equal(_sq_norm(d), want)


@pytest.mark.parametrize("seed", [0, 3, 6])
def test_fast_sizes_are_the_painted_pixel_counts(seed):
    # the fast method's sizes (the components' block pixel counts less the depth edges'
    # dropped pixels) are the labelled pixels counted on the painted image, walls layer too
    from semsynth.perception.walls import wall_mask

    kind = ("room", "stairs_up", "furniture")[seed % 3]
    fr = render(make_scene(seed, kind=kind), CAM, Pose(1.2, 15.0, 0.0), noise=True, seed=seed)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM, depth=fr.depth)
    pts = res.pose.to_ground(CAM.backproject(fr.depth))
    occ = res.occupied() & np.isfinite(fr.depth)
    for apart in (None, wall_mask(pts, occ, floor=res.mask)):
        seg = segment.segment(pts, occ, "fast", segment.SegmentParams(focal_px=CAM.fx),
                              camera_height_m=res.pose.height_m, apart=apart)
        counted = np.bincount(seg.labels.ravel() + 1, minlength=seg.n_segments + 1)[1:]
        assert seg.n_segments > 0
        np.testing.assert_array_equal(np.asarray(seg.sizes), counted)


def test_paint_is_the_plain_one():
    # _paint (np.repeat and cv2.copyTo onto -1) gives the image the first-written paint
    # gave (cv2's nearest-neighbour resize, the far pixels dropped, np.copyto off the
    # occupied pixels): frames a whole number of blocks and not (padded blocks)
    import cv2

    def plain(blocks, occ):
        h, w = occ.shape
        hb, wb = blocks.label.shape
        b = blocks.block
        lab = cv2.resize(blocks.label, (wb * b, hb * b), interpolation=cv2.INTER_NEAREST)
        lab[blocks.far] = -1
        lab = lab[:h, :w]
        np.copyto(lab, np.int32(-1), where=~occ)
        return lab

    fr = render(make_scene(4, kind="furniture"), CAM, Pose(1.1, 20.0, 0.0), noise=True, seed=4)
    res = ground.detect_ground(CAM.backproject(fr.depth), CAM, depth=fr.depth)
    pts = res.pose.to_ground(CAM.backproject(fr.depth))
    occ = res.occupied() & np.isfinite(fr.depth)
    p = segment.SegmentParams(focal_px=CAM.fx)
    for rows, cols in ((480, 640), (478, 637)):
        o = np.ascontiguousarray(occ[:rows, :cols])
        blocks = segment._fast_blocks(np.ascontiguousarray(pts[:rows, :cols]), o, p, res.pose.height_m)
        assert blocks.k > 0 and blocks.far[0].size > 0  # segments and depth-edge pixels painted
        np.testing.assert_array_equal(segment._paint(blocks, o), plain(blocks, o))

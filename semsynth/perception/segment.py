"""Segmentation of the occupied space into coarse objects.

Two methods with one result type:

* ``"dbscan"``: the paper's method as in the authors' code: a 10 mm voxel-downsampled
  cloud (voxel centroids, like Open3D's ``voxel_down_sample``) clustered by
  scikit-learn's DBSCAN with eps = 0.05 m and min_samples = 60; every pixel takes the
  label of its voxel (DBSCAN noise = -1).
* ``"fast"`` (default): connected components on the organised depth grid. The image is
  cut into ``block`` x ``block`` pixel blocks; each block with occupied pixels is
  represented by the mean of its points; blocks that touch (4-neighbourhood), and blocks
  two apart across an empty one (a dropout of Kinect pixels must not cut an object in
  two; such a bridge links the two blocks only, never the empty block's other
  neighbours), are linked when their representatives are closer than eps plus the expected
  spacing of the blocks at that range. The components come from ``cv2``'s labelling of
  an image of that graph. Each pixel takes its block's label, except that in a block
  whose points spread wider than ``pixel_eps`` (one that straddles a depth edge) the
  pixels farther than that from the block mean stay unlabelled rather than join the
  wrong object. Segments with fewer than ``min_pixels`` pixels are dropped.

Both join surfaces closer than 5 cm and split those farther apart, so they find the
same segments on typical frames; :func:`agreement` measures how well.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from semsynth.errors import InputError


@dataclass(frozen=True)
class SegmentParams:
    """Settings of both methods (DBSCAN values from the authors' code)."""

    eps_m: float = 0.05  # DBSCAN neighbourhood radius: 0.05 m (authors' code)
    min_samples: int = 60  # DBSCAN core-point count (authors' code)
    voxel_m: float = 0.01  # voxel size of the downsampling: 10 mm (authors' code)
    # fast method: block size in pixels; 4 px at 2.5 m is 17 mm, about the authors'
    # 10 mm voxel at the ranges where objects sit, and makes the graph 16x smaller.
    block: int = 4
    # focal length (px) used for the expected spacing of neighbouring blocks; the
    # Kinect v1's 582.6 px (camera.KINECT1). Only scales a tolerance.
    focal_px: float = 582.6
    # Link blocks two apart across one empty block (Kinect dropouts, thin gaps). Measured
    # here: the real frame (21 % dropouts) gives 11 segments with, 14 without; the sim
    # frames (few dropouts) the same recall either way. Diagonal links and links 3-6
    # blocks long changed recall on 40 sim frames by at most one object.
    bridge: bool = True
    # a pixel keeps its block's label when within this distance of the block mean (m):
    # a block holds points at most ~block * 7 mm apart on a surface at 4 m, so 0.1 m
    # only rejects the pixels of a block that straddles a depth edge.
    pixel_eps_m: float = 0.10
    # Smallest segment kept (pixels): ~0.01 m^2 of surface at 2.5 m (a pixel is 4.3 mm
    # there); DBSCAN at min_samples 60 over 10 mm voxels cannot form clusters much smaller
    # than ~60 cm^2 either.
    min_pixels: int = 400
    # Fast method: a smaller segment, of min_far_pixels or more, is kept when its surface
    # (seen square to the ray: its blocks' pixels x (range / focal)^2) is min_area_m2 or
    # more: what 400 px are at 2.5 m under the Kinect v1's 582.6 px focal length. Far away a
    # pixel minimum alone dropped whole objects: 35 of the 58 furniture objects lost on
    # rendered rooms 910000-980000 lay in no segment (benchmarks/lost.py), most of them
    # stools and chairs at 3-3.7 m with 400-850 px read, in pieces of 100-350. 200 px is
    # that area at 3.6 m (Kinect v1), enough points for the classifier (MIN_POINTS 50) and
    # the features' sampling. Near pieces under min_pixels that lie by a larger one are
    # dropped by the merge (merge.FRAGMENT_PX). Measured in docs/REAL_ROOMS.md ("Whole objects").
    min_far_pixels: int = 200
    min_area_m2: float = 400 * (2.5 / 582.6) ** 2
    # Horizontal-surface links (see _fast; used when the camera height is known): the two
    # blocks' heights may differ by at most flat_dy_m (3 cm: Kinect noise at 4 m is 23 mm
    # along the ray, less vertically at a graze), and the grazing sine is floored at 0.2
    # (tolerance at most 5 block spacings): measured here, 0.1 let the real frame's chair
    # join the curtain behind it, 0.2 keeps it whole and the demo's table top too.
    flat_dy_m: float = 0.03
    min_grazing_sine: float = 0.2
    # segment()'s ``apart`` pixels (walls), fast method: True, one pass over the frame with
    # the blocks that are at least half apart pixels as a layer linked to nothing else
    # (_fast_blocks' ``layer``); False, each layer segmented on its own (two passes: the
    # apart pixels' blocks then hold only them). Measured here: segment() on the real
    # Kinect frame 8.3 -> 5.3 ms (thread time, median of 100 interleaved calls); against the
    # two passes, adjusted Rand index median 0.985, lowest 0.930 (that frame) over the 8
    # frames with walls among the 8 real frames and benchmarks/pipeline.py's 20 rendered
    # ones; benchmarks/real_frames.py, rooms 910000 and 920000 (60 each) and the 8 real
    # frames: right, wrong, unlabelled, flights and false alarms unchanged, one more extra
    # piece (room 920044). A block counted the layer's only when all its occupied pixels are
    # apart gave a median 0.974, lowest 0.873: at least half it is.
    apart_layer: bool = True


@dataclass
class Segmentation:
    """Per-pixel segment labels: -1 none, 0..n_segments-1, ordered by size (largest first)."""

    labels: np.ndarray
    method: str
    n_segments: int
    # pixels per segment (n_segments,), when the maker counted them (segment() does);
    # features use it for the true point counts without another pass over the frame
    sizes: np.ndarray | None = None
    # ids of the segments made of segment()'s ``apart`` pixels (all their pixels are apart
    # ones, no other segment holds any), None when nothing was kept apart
    apart_ids: tuple[int, ...] | None = None


@dataclass(frozen=True)
class Agreement:
    """How well two label images agree (over pixels labelled by either)."""

    ari: float  # adjusted Rand index, unlabelled (-1) counted as a class of its own
    matched_iou: float  # size-weighted mean over segments of A of their best IoU in B
    n_a: int
    n_b: int
    # ARI over the pixels both label: do they group alike where both see an object?
    # (DBSCAN leaves sparse surfaces, e.g. a box top at a grazing angle, as noise, which
    # lowers ``ari`` without any disagreement about the segments.)
    ari_both: float = 1.0


def _check(points_ground: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    if not isinstance(points_ground, np.ndarray) or points_ground.ndim != 3 or points_ground.shape[2] != 3:
        raise InputError(f"points must be an (H, W, 3) array, got shape {getattr(points_ground, 'shape', None)}")
    occupied = np.asarray(occupied, dtype=bool)
    if occupied.shape != points_ground.shape[:2]:
        raise InputError(f"occupied mask is {occupied.shape}, points are {points_ground.shape[:2]}")
    # a point is NaN in all three coordinates or none (camera.backproject, Pose.to_ground)
    return occupied & np.isfinite(points_ground[..., 1])


def _relabel(labels: np.ndarray, min_pixels: int) -> tuple[np.ndarray, int, np.ndarray]:
    """Renumber labels 0..K-1 by decreasing size, dropping segments under min_pixels."""
    flat = labels.ravel()
    valid = flat >= 0
    if not valid.any():
        return np.full(labels.shape, -1, dtype=np.int32), 0, np.zeros(0, dtype=np.int64)
    counts = np.bincount(flat[valid])
    order = np.argsort(-counts, kind="stable")
    keep = order[counts[order] >= max(1, min_pixels)]
    lut = np.full(counts.size, -1, dtype=np.int32)
    lut[keep] = np.arange(keep.size, dtype=np.int32)
    out = np.full(flat.shape, -1, dtype=np.int32)
    out[valid] = lut[flat[valid]]
    return out.reshape(labels.shape), int(keep.size), counts[keep].astype(np.int64)


@dataclass
class _Blocks:
    """The fast method's segments on its block grid, before they are painted on the pixels
    (:func:`_paint`): the numbering can then change on the blocks, not on every pixel."""

    label: np.ndarray  # (hb, wb) int32: segment 0..k-1 by decreasing size, -1 none
    k: int
    counts: np.ndarray  # exact pixels per segment (k,)
    far: tuple[np.ndarray, np.ndarray]  # rows, columns of the pixels a depth edge drops
    block: int
    # (hb, wb) bool: the blocks of the ``layer`` pixels (_fast_blocks), None without a layer
    layer: np.ndarray | None = None


def _fast(
    points: np.ndarray, occ: np.ndarray, p: SegmentParams, camera_height_m: float | None = None
) -> tuple[np.ndarray, int, np.ndarray]:
    """Labels (H, W) int32 0..K-1 by decreasing size (-1 none), K and the sizes."""
    blocks = _fast_blocks(points, occ, p, camera_height_m)
    return _paint(blocks, occ), blocks.k, blocks.counts


def _paint(blocks: _Blocks, occ: np.ndarray) -> np.ndarray:
    """Each occupied pixel takes its block's label, but the depth edges' far pixels."""
    h, w = occ.shape
    b = blocks.block
    # each block's label on its b x b pixels by two np.repeat (0.08 against 0.27 ms for
    # cv2.resize's nearest neighbour of int32 on a VGA frame), then copied onto the
    # occupied pixels of a -1 image (cv2.copyTo: 0.22 against 0.50 ms for the whole paint
    # with np.copyto's where=~occ; measured here on the real Kinect frame, one thread)
    lab = np.repeat(np.repeat(blocks.label, b, axis=1), b, axis=0)
    lab[blocks.far] = -1
    out = np.full((h, w), -1, dtype=np.int32)
    cv2.copyTo(np.ascontiguousarray(lab[:h, :w]), occ.view(np.uint8), out)
    return out


def _join_components(n: int, ea: np.ndarray, ec: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of nodes 0..n-1 under the edges (ea[i], ec[i]): their count and
    each node's component, numbered by its lowest node (the numbering of scipy's
    ``connected_components``, which this replaces: its sparse-matrix set-up cost ~0.4 ms
    per call on the real frame's few hundred components, measured here).

    Every node points at a lower (or the same) node of its component; each round hooks the
    two ends of every edge onto the lower of their roots, then jumps pointers to the roots,
    until every edge's ends share a root: the lowest node of the component."""
    root = np.arange(n)
    while True:
        ra, rc = root[ea], root[ec]
        if np.array_equal(ra, rc):
            break
        lo = np.minimum(ra, rc)
        np.minimum.at(root, ra, lo)
        np.minimum.at(root, rc, lo)
        while True:
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt
    uniq, inverse = np.unique(root, return_inverse=True)
    return int(uniq.size), inverse


def _sq_norm(v: np.ndarray) -> np.ndarray:
    """Squared length of (..., 3) float32 vectors, summed as np.einsum("...k,...k->...", v,
    v) sums them, ((x^2 + y^2) + z^2), the same float32 numbers (tests/test_segment.py):
    0.025 against 0.115 ms for einsum on the block grid of a VGA frame (160 x 120 blocks,
    measured here, one thread)."""
    d2 = v[..., 0] ** 2
    d2 += v[..., 1] ** 2
    d2 += v[..., 2] ** 2
    return d2


def _fast_blocks(
    points: np.ndarray, occ: np.ndarray, p: SegmentParams, camera_height_m: float | None = None,
    layer: np.ndarray | None = None,
) -> _Blocks:
    """:func:`_fast` up to the pixels: its segments on the block grid.

    ``layer``: occupied pixels of a layer of their own (walls: :func:`segment`'s ``apart``).
    A block belongs to the layer when at least half of its occupied pixels do, and blocks
    link only within their layer, so no segment holds blocks of both."""
    h, w = occ.shape
    b = max(1, int(p.block))
    hb, wb = -(-h // b), -(-w // b)
    occ_u8 = occ.view(np.uint8)
    pp = np.zeros((hb * b, wb * b, 3), dtype=np.float32)
    cv2.copyTo(points, occ_u8, pp[:h, :w])
    oo = np.zeros((hb * b, wb * b), dtype=np.float32)
    oo[:h, :w] = occ
    # block means by area averaging (cv2 sums a block and divides by its size)
    mean_p = cv2.resize(pp, (wb, hb), interpolation=cv2.INTER_AREA)
    frac = cv2.resize(oo, (wb, hb), interpolation=cv2.INTER_AREA)
    has = frac > 0
    none = (np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp))
    in_layer = None
    if layer is not None:
        ll = np.zeros((hb * b, wb * b), dtype=np.float32)
        ll[:h, :w] = layer
        # the layer's share of the block's occupied pixels, at least half (both means over b x b)
        in_layer = has & (cv2.resize(ll, (wb, hb), interpolation=cv2.INTER_AREA) * 2 >= frac)
    if not has.any():
        return _Blocks(np.full((hb, wb), -1, dtype=np.int32), 0, np.zeros(0, dtype=np.int64), none, b, in_layer)
    # block means; an empty block is 0 / 0 = NaN (what marks "no representative")
    with np.errstate(invalid="ignore"):
        rep = mean_p / frac[..., None]
    # expected spacing of neighbouring blocks on a surface: block * range / focal; the
    # range is approximated by the horizontal distance (exact enough for a tolerance)
    spacing = (b / p.focal_px) * np.hypot(rep[..., 0], rep[..., 2])
    # The block graph drawn as an image twice the size: block (i, j) at pixel (2i, 2j),
    # a link to its right / lower neighbour at (2i, 2j+1) / (2i+1, 2j); cv2's 4-connected
    # components of that image are the graph's components (~0.2 ms, against ~3 ms for
    # scipy.sparse.csgraph on the same graph, measured here).
    img = np.zeros((2 * hb - 1, 2 * wb - 1), dtype=np.uint8)
    img[0::2, 0::2] = has
    grazing = None
    # each block's squared range from the camera (the surface its pixels stand for, below):
    # the horizontal distance, and the height off the camera where that is known
    range2 = rep[..., 0] ** 2 + rep[..., 2] ** 2
    if camera_height_m is not None and np.isfinite(camera_height_m):
        # On a horizontal surface (a table top, a seat) seen from the camera at height H
        # the ray meets it at an angle whose sine is |H - y| / range, and neighbouring
        # blocks lie spacing / sine apart: a table top 0.45 m below the camera at 2.6 m
        # has blocks ~11 cm apart against a ~7 cm 3-D tolerance (measured on the demo
        # scene, where it fell apart in strips). Such links are accepted when the two
        # blocks are at the same height; the sine is floored at 0.2 (see min_grazing_sine).
        with np.errstate(invalid="ignore", divide="ignore"):
            dy_cam = np.abs(np.float32(camera_height_m) - rep[..., 1])
            range2 = range2 + dy_cam**2
            rng = np.sqrt(range2)
            grazing = spacing / np.maximum(dy_cam / rng, np.float32(p.min_grazing_sine))
    bridges: list[tuple[np.ndarray, np.ndarray]] = []  # (block a, block c) flat indices, linked over a gap
    with np.errstate(invalid="ignore"):
        for dr, dc in ((0, 1), (1, 0)):
            a, c = rep[:hb - dr, :wb - dc], rep[dr:, dc:]
            diff = a - c
            thr = p.eps_m + spacing[:hb - dr, :wb - dc]
            ok = _sq_norm(diff) < thr * thr
            if grazing is not None and dr == 1:  # only image rows stretch on a horizontal surface
                flat = np.abs(diff[..., 1]) < np.float32(p.flat_dy_m)
                thr_h = p.eps_m + grazing[:hb - dr, :wb - dc]
                ok |= flat & (diff[..., 0] ** 2 + diff[..., 2] ** 2 < thr_h * thr_h)
            if in_layer is not None:  # no link between the layer and the rest
                ok &= in_layer[:hb - dr, :wb - dc] == in_layer[dr:, dc:]
            img[dr::2, dc::2][:hb - dr, :wb - dc] |= ok
            if p.bridge:
                # a link over one empty block (a Kinect dropout). It is kept as an edge
                # between the two blocks, not drawn through the empty block's node: a
                # horizontal and a vertical bridge over the same empty block would meet
                # there and join four blocks that are only pairwise close.
                # Only pairs of blocks with points around an empty one are tested (a few
                # per cent of the grid): the same distances, on those pairs alone.
                ii, jj = np.nonzero(~has[dr:hb - dr, dc:wb - dc] & has[:hb - 2 * dr, :wb - 2 * dc]
                                    & has[2 * dr:, 2 * dc:])
                if ii.size:
                    diff = rep[ii, jj] - rep[ii + 2 * dr, jj + 2 * dc]
                    thr = p.eps_m + 2 * spacing[ii, jj]
                    ok2 = _sq_norm(diff) < thr * thr
                    if in_layer is not None:
                        ok2 &= in_layer[ii, jj] == in_layer[ii + 2 * dr, jj + 2 * dc]
                    ii, jj = ii[ok2], jj[ok2]
                    if ii.size:
                        bridges.append((ii * wb + jj, (ii + 2 * dr) * wb + jj + 2 * dc))
    n_comp, comp_img = cv2.connectedComponents(img, connectivity=4, ltype=cv2.CV_32S)
    comp_blocks = comp_img[0::2, 0::2]
    if bridges:
        # merge the components the bridges link (a graph over components: small)
        ea = np.concatenate([comp_blocks.ravel()[a] for a, _ in bridges])
        ec = np.concatenate([comp_blocks.ravel()[c] for _, c in bridges])
        n_comp, merged = _join_components(n_comp, ea, ec)
        comp_blocks = merged.astype(np.int32)[comp_blocks]
    comp = comp_blocks[has]
    # sizes in pixels and in surface (each block's pixels x (range / focal)^2), relabel by
    # decreasing size, drop small ones (on blocks: cheap)
    px = np.rint(frac[has] * b * b).astype(np.int64)
    size = np.bincount(comp, weights=px, minlength=n_comp)
    area = np.bincount(comp, weights=px * range2[has].astype(np.float64), minlength=n_comp) / (p.focal_px**2)
    order = np.argsort(-size, kind="stable")
    far_ok = area >= p.min_area_m2
    least = max(1, min(p.min_pixels, p.min_far_pixels))
    keep = order[(size[order] >= max(1, p.min_pixels)) | (far_ok[order] & (size[order] >= least))]
    lut = np.full(n_comp, -1, dtype=np.int32)
    lut[keep] = np.arange(keep.size, dtype=np.int32)
    block_label = np.full((hb, wb), -1, dtype=np.int32)
    block_label[has] = lut[comp]
    # per pixel: its block's label (_paint); in the few blocks whose points spread wider
    # than pixel_eps (a block across a depth edge), only the pixels near the block mean keep it
    # exact pixel counts per kept segment: the blocks' occupied counts (the component sizes
    # above: integer sums, exact in float64), less the pixels the depth-edge refinement
    # below drops (no pass over the frame for it)
    k = int(keep.size)
    counts = size[keep].astype(np.int64)
    # spread from the forward coordinate alone (E[z^2] - E[z]^2): a depth edge changes it
    # most, and one channel costs a third of three
    zz = cv2.extractChannel(pp, 2)  # contiguous: squaring a strided channel costs twice as much
    np.multiply(zz, zz, out=zz)
    mean_z2 = cv2.resize(zz, (wb, hb), interpolation=cv2.INTER_AREA)
    with np.errstate(invalid="ignore"):  # NaN on empty blocks: never above the bound
        var = mean_z2 / frac - rep[..., 2] ** 2
        bi, bj = np.nonzero(var > np.float32((p.pixel_eps_m / 2) ** 2))
    far_px = none
    if bi.size:
        far_px, gone = _edge_pixels(pp, oo, rep, block_label, bi, bj, b, p.pixel_eps_m)
        if gone.size:
            counts -= np.bincount(gone, minlength=k)[:k]
    # block sizes decided the order and the minimum; renumber by the exact counts if
    # the dropped edge pixels change either (on the blocks: the pixels are painted after)
    kept_ok = (counts >= max(1, p.min_pixels)) | (far_ok[keep] & (counts >= least))
    if k and (not kept_ok.all() or (np.diff(counts) > 0).any()):
        order = np.argsort(-counts, kind="stable")
        order = order[kept_ok[order]]
        lut = np.full(k + 1, -1, dtype=np.int32)
        lut[order + 1] = np.arange(order.size, dtype=np.int32)
        block_label = lut[block_label + 1]
        k = int(order.size)
        counts = counts[order]
    return _Blocks(block_label, k, counts, far_px, b, in_layer)


def _edge_pixels(
    pp: np.ndarray, oo: np.ndarray, rep: np.ndarray, block_label: np.ndarray, bi: np.ndarray, bj: np.ndarray,
    b: int, pixel_eps_m: float,
) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """In the blocks (bi, bj) that straddle a depth edge: the occupied pixels at least
    ``pixel_eps_m`` from their block's mean (rows, columns: C order, block by block) and
    each one's block label (those >= 0: the segment it leaves).

    The blocks are read whole from a (hb, b, wb, b, 3) view of the padded cloud: a block's
    rows are b contiguous points, against one gather per pixel (~4 x slower on the real
    Kinect frame's edge blocks, measured here); the same float32 differences and sums."""
    hb, wb = rep.shape[:2]
    blocks = pp.reshape(hb, b, wb, b, 3)[bi, :, bj]  # (n, b, b, 3): row offset, column offset
    diff = blocks - rep[bi, bj][:, None, None, :]
    # the sum over x, y, z as numpy sums three float32 values, ((x + y) + z), without its
    # slow reduction over an axis of three
    d2 = diff[..., 0] ** 2
    d2 += diff[..., 1] ** 2
    d2 += diff[..., 2] ** 2
    far = (d2 >= np.float32(pixel_eps_m ** 2)) & (oo.reshape(hb, b, wb, b)[bi, :, bj] > 0)
    n, r, c = np.nonzero(far)
    gone = block_label[bi, bj][n]
    return (bi[n] * b + r, bj[n] * b + c), gone[gone >= 0]


def _dbscan(points: np.ndarray, occ: np.ndarray, p: SegmentParams) -> np.ndarray:
    from sklearn.cluster import DBSCAN

    h, w = occ.shape
    out = np.full(h * w, -1, dtype=np.int64)
    idx = np.flatnonzero(occ.ravel())
    if idx.size == 0:
        return out.reshape(h, w)
    pts = points.reshape(-1, 3)[idx].astype(np.float64)
    keys = np.floor(pts / p.voxel_m).astype(np.int64)
    keys -= keys.min(axis=0)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inverse = np.unique(flat, return_inverse=True)
    n_vox = int(inverse.max()) + 1
    cnt = np.bincount(inverse, minlength=n_vox).astype(np.float64)
    cent = np.stack([np.bincount(inverse, weights=pts[:, i], minlength=n_vox) for i in range(3)], axis=1)
    cent /= cnt[:, None]
    vox_label = DBSCAN(eps=p.eps_m, min_samples=p.min_samples).fit_predict(cent)
    out[idx] = vox_label[inverse]
    return out.reshape(h, w)


def segment(
    points_ground: np.ndarray,
    occupied: np.ndarray,
    method: str = "fast",
    params: SegmentParams | None = None,
    camera_height_m: float | None = None,
    apart: np.ndarray | None = None,
) -> Segmentation:
    """Split the occupied pixels of an organised ground-frame cloud into segments.

    ``camera_height_m`` (the fast method only) lets surfaces seen at a grazing angle,
    such as table tops, stay whole: see :func:`_fast`. ``apart``: occupied pixels that are
    segmented on their own, never linked to the others (walls: see perception.walls).
    """
    if method not in ("fast", "dbscan"):
        raise InputError(f"unknown segmentation method {method!r} (known: fast, dbscan)")
    params = params or SegmentParams()
    occ = _check(points_ground, occupied)
    if apart is not None:
        apart = np.asarray(apart, dtype=bool) & occ
        if apart.any():
            if method == "fast" and params.apart_layer:
                return _fast_layered(points_ground.astype(np.float32, copy=False), occ, apart, params,
                                     camera_height_m)
            return _segment_apart(points_ground, occ, apart, method, params, camera_height_m)
    seg = _layer(points_ground.astype(np.float32, copy=False), occ, method, params, camera_height_m)
    if apart is not None:  # asked for, none there
        seg.apart_ids = ()
    return seg


def _fast_layered(pts: np.ndarray, occ: np.ndarray, apart: np.ndarray, params: SegmentParams,
                  camera_height_m: float | None) -> Segmentation:
    """:func:`segment` with the ``apart`` pixels as a layer of one pass (SegmentParams.apart_layer):
    a block at least half apart pixels is the layer's, whole, and links only to the layer's."""
    blocks = _fast_blocks(pts, occ, params, camera_height_m, layer=apart)
    ids = np.unique(blocks.label[blocks.layer & (blocks.label >= 0)]) if blocks.layer is not None else ()
    return Segmentation(_paint(blocks, occ), "fast", blocks.k, blocks.counts,
                        apart_ids=tuple(int(v) for v in ids))


def _segment_apart(
    points: np.ndarray, occ: np.ndarray, apart: np.ndarray, method: str, params: SegmentParams,
    camera_height_m: float | None,
) -> Segmentation:
    """:func:`segment` with the ``apart`` pixels segmented on their own (see there).

    The apart pixels are segmented on their bounding box only, cut on the fast method's
    block grid (the box starts on a block edge, so every block holds the same pixels as
    in the whole frame, and the blocks outside it hold no apart pixel: the segments are
    the same as over the whole frame at a fraction of the cost). The two label images
    are joined by their sizes, largest first, the rest's segments before the apart ones'
    on a tie (what a relabelling pass over the joined image gives, without that pass).
    """
    pts = points.astype(np.float32, copy=False)
    b = max(1, int(params.block)) if method == "fast" else 1
    rows = np.flatnonzero(apart.any(axis=1))
    cols = np.flatnonzero(apart.any(axis=0))
    box = np.s_[(rows[0] // b) * b : rows[-1] + 1, (cols[0] // b) * b : cols[-1] + 1]
    rest_occ, own_occ = occ & ~apart, np.ascontiguousarray(apart[box])
    if method == "fast":
        return _fast_apart(pts, rest_occ, own_occ, box, params, camera_height_m)
    # the masks are checked already (segment): the layers go straight to the method
    rest = _layer(pts, rest_occ, method, params, camera_height_m)
    own = _layer(pts[box], own_occ, method, params, camera_height_m)
    if own.n_segments == 0:
        return Segmentation(rest.labels, method, rest.n_segments, rest.sizes, apart_ids=())
    n_rest = rest.n_segments
    rank, sizes = _joint_rank(rest.sizes, own.sizes)
    lut = np.concatenate([np.array([-1], dtype=np.int32), rank[:n_rest]])
    labels = lut[rest.labels + 1]
    own_lab = own.labels
    on = own_lab >= 0
    labels[box][on] = rank[n_rest + own_lab[on]]
    return Segmentation(labels=labels, method=method, n_segments=int(rank.size), sizes=sizes,
                        apart_ids=tuple(int(v) for v in np.sort(rank[n_rest:])))


def _joint_rank(rest_sizes: np.ndarray, own_sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The joined numbering of two layers' segments: largest first, the rest's before the
    apart ones' on a tie (stable). Returns the new id of each (rest first) and the sizes."""
    sizes = np.concatenate([rest_sizes, own_sizes])
    order = np.argsort(-sizes, kind="stable")
    rank = np.empty(order.size, dtype=np.int32)
    rank[order] = np.arange(order.size, dtype=np.int32)
    return rank, sizes[order]


def _fast_apart(pts: np.ndarray, rest_occ: np.ndarray, own_occ: np.ndarray, box: tuple, params: SegmentParams,
                camera_height_m: float | None) -> Segmentation:
    """_segment_apart for the fast method: both layers are numbered jointly on their block
    grids and painted once (the same labels as painting each and relabelling the pixels)."""
    rest = _fast_blocks(pts, rest_occ, params, camera_height_m)
    own = _fast_blocks(pts[box], own_occ, params, camera_height_m)
    if own.k == 0:
        return Segmentation(_paint(rest, rest_occ), "fast", rest.k, rest.counts, apart_ids=())
    rank, sizes = _joint_rank(rest.counts, own.counts)
    none = np.array([-1], dtype=np.int32)
    rest.label = np.concatenate([none, rank[: rest.k]])[rest.label + 1]
    own.label = np.concatenate([none, rank[rest.k :]])[own.label + 1]
    labels = _paint(rest, rest_occ)
    own_lab = _paint(own, own_occ)
    # the apart pixels' labels over the rest's in place (no gather and scatter of them)
    np.copyto(labels[box], own_lab, where=own_lab >= 0)
    return Segmentation(labels=labels, method="fast", n_segments=int(rank.size), sizes=sizes,
                        apart_ids=tuple(int(v) for v in np.sort(rank[rest.k :])))


def _layer(pts: np.ndarray, occ: np.ndarray, method: str, params: SegmentParams,
           camera_height_m: float | None) -> Segmentation:
    """One method over float32 points and a checked mask (segment() without its checks)."""
    if method == "fast":
        labels, k, sizes = _fast(pts, occ, params, camera_height_m)
    else:
        labels, k, sizes = _relabel(_dbscan(pts, occ, params), 1)
    return Segmentation(labels=labels, method=method, n_segments=k, sizes=sizes)


def _labelled(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two label images' values at the pixels labelled in either, shifted so 0 = unlabelled."""
    a = np.asarray(a).ravel().astype(np.int64)
    b = np.asarray(b).ravel().astype(np.int64)
    if a.shape != b.shape:
        raise InputError(f"label images differ in size: {a.size} vs {b.size} pixels")
    sel = (a >= 0) | (b >= 0)
    return a[sel] + 1, b[sel] + 1


def _contingency(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel counts of every (label in a, label in b) pair, and the row and column sums."""
    na, nb = (int(a.max()) + 1, int(b.max()) + 1) if a.size else (1, 1)
    table = np.bincount(a * nb + b, minlength=na * nb).reshape(na, nb)
    return table, table.sum(axis=1), table.sum(axis=0)


def agreement(labels_a: np.ndarray, labels_b: np.ndarray) -> Agreement:
    """Adjusted Rand index and matched IoU between two label images (-1 = none).

    Only pixels labelled in at least one image count, so two segmentations of a frame
    that is mostly floor are not called similar just for agreeing on the floor.
    """
    from sklearn.metrics import adjusted_rand_score  # 0.7 s to import: only evaluations need it

    a, b = _labelled(labels_a, labels_b)
    table, ra, cb = _contingency(a, b)
    n = float(table.sum())
    n_a, n_b = table.shape[0] - 1, table.shape[1] - 1
    if n == 0:
        return Agreement(ari=1.0, matched_iou=1.0, n_a=0, n_b=0)
    ari = float(adjusted_rand_score(a, b))
    both = (a > 0) & (b > 0)
    ari_both = float(adjusted_rand_score(a[both], b[both]))
    if n_a == 0:
        miou = 1.0 if n_b == 0 else 0.0
    else:
        inter = table[1:, 1:].astype(np.float64)
        union = ra[1:, None] + cb[None, 1:] - inter
        with np.errstate(invalid="ignore", divide="ignore"):
            iou = np.where(union > 0, inter / union, 0.0)
        best = iou.max(axis=1) if n_b else np.zeros(n_a)
        miou = float((best * ra[1:]).sum() / max(1, ra[1:].sum()))
    return Agreement(ari=ari, matched_iou=miou, n_a=n_a, n_b=n_b, ari_both=ari_both)

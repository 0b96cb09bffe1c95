"""Whole objects: pieces of one object seen in top view become one segment; floor remnants go.

The image-space segmentation splits an object wherever its pixels part: a table's legs from
its top (the top hides the leg's upper end), a toilet's tank from its bowl, a chair's back
from its seat, the steps of a flight when the risers are unseen. Seen from above they are
one thing: their footprints overlap, or touch. :func:`merge_pieces` joins them:

* **stacked**: a piece whose footprint lies at least half (``MIN_OVERLAP``) inside another's
  and whose height range lies above or below it, or within it, is part of it when it is
  tiny (legs under a top) or of like footprint (a shelf unit's upper half over its lower
  half, a seat over its base) - not a chair's seat under a desk's top;
* **under a top**: a piece whose footprint lies nested in another's (``NESTED``), wholly
  below it, with a level part of the other over it, is what holds that top up - a table's
  legs and rails, whatever their piece's size - unless it has a level surface of its own
  (``LEVEL_SHARE``: a chair's seat, a stool pushed under a desk); a piece nested in another's
  footprint and standing on it (a bookshelf's top board) is part of it too;
* **one on the other**: like-sized pieces whose footprints touch (within ``TOUCH_M``), one
  standing on the other (a hutch on a dresser, its hull mostly behind the dresser's): two
  objects side by side on the floor stand on neither;
* **touching**: a small upright piece (footprint under ``SMALL_AREA_M2``, taller than it is
  wide) whose footprint comes within ``TOUCH_M`` of a larger one is part of it (a toilet's
  tank behind its bowl, a leg, an armrest);

a tiny piece (stacked or touching) joins only with evidence that it belongs (:func:`_part_of`):
it stands on the other, the other runs on into it in the same top-view cells or in the same
face, or a level part of the other (a top) lies over it. Being near is no evidence: a stool
at the foot of a cabinet, an ottoman by a bed, a chair before a cabinet are objects of
their own;

* **one flight**: a piece off the floor, beyond and above a flight (:func:`find_treads`)
  and within a tread of it in top view, is the flight's upper part;

and drops *floor remnants*: segments whose height (their 90th percentile above the floor)
is under ``MIN_OBJECT_HEIGHT_M``, what stays of the floor after the ground stage at a
plane fit's edge, and *fragments*: pieces under ``FRAGMENT_PX`` pixels near a larger one.
Stairwells (segments below the floor made of treads) are kept apart.
Rendered rooms with instance truth (benchmarks/real_frames.py) measure what it does.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from semsynth.perception.features import FeatureThresholds, SegmentFeatures, footprint, size_class
from semsynth.perception.quantile import median, percentile
from semsynth.perception.segment import Segmentation, SegmentParams
from semsynth.perception.stairs import RISER_M, find_treads

# Half of the smaller footprint inside the larger: less is two objects side by side whose
# hulls clip each other's corners (convex hulls of L-shapes overlap a little; assumed).
MIN_OVERLAP = 0.5
# Two pieces of one object part in the image at most by the gap between a table's top and
# its leg's visible end: a few cm. 5 cm is two Kinect v1 sigmas at 4.2 m (1.425e-3 z^2).
TOUCH_M = 0.05
# A touching piece is merged only when it is smaller than any free-standing furniture's
# footprint in the shape generators (the smallest: a stool, 0.30 m across = 0.07 m^2, Neufert),
# so a chair that stands against a table keeps its own segment.
SMALL_AREA_M2 = 0.07
# Stacked pieces join when their footprints are of like size (the smaller at least 0.3 of
# the larger: a shelf unit's upper half over its lower half, a chair's seat over its base)
# or the piece is tiny (legs); a seat under a desk's top (0.05 of it on tum_open3d, 0.16 on
# realsense_aims) is a chair under a desk. 0.3 is assumed, between those and the 0.8-1.0 of
# the rendered rooms' split pieces.
LIKE_SIZED = 0.3
# A piece whose footprint lies this much inside a top's, wholly below it, with a level part of
# the top over it, is what stands under that top (a table's legs, whatever their piece's
# size: two or four legs and a rail make a piece of 0.1-0.34 m^2, over SMALL_AREA_M2).
# Measured on design rooms 940000-980000 (60 each): the split pieces under table tops lie
# 0.96-1.00 inside them; a chair's seat under a desk (test_merge) lies half under it.
NESTED = 0.9
# ... unless the piece has a level surface of its own: at least LEVEL_SHARE of its points
# within LEVEL_BAND_M under its height (the 90th percentile; 5 cm is TOUCH_M, two Kinect v1
# sigmas at 4.2 m). Legs stand upright, their points spread over their height: 0.15-0.30 of
# them in that band (one piece 0.55) on design rooms 940000-980000; a chair's seat under the
# table on 7scenes_redkitchen holds 1.0, a swivel chair's base under the desk on tum_open3d
# 0.78. Half is assumed: most of the piece in one level band is a surface.
LEVEL_BAND_M = 0.05
LEVEL_SHARE = 0.5
# Vertical ranges within this count as stacked (one above the other), not side by side.
STACK_SLACK_M = 0.05
# A tiny piece is part of a larger one only with evidence, not for being near it: it stands
# on it (its bottom at the other's top: a tank on a bowl) or a level part of the other lies
# over it (a table's top over its legs). Over it: the other's points in the same TOP_CELL_M
# top-view cells (5 cm: TOUCH_M), above the piece, spread over at most TOP_SPREAD_M in height
# (10th-90th percentile). Measured on the real frames (nyu_slambook2_ch5_1, 7scenes,
# sunrgbd_kv2, tum_open3d): table tops over their legs spread 0.01-0.05 m, while the faces
# over pieces that are objects of their own spread 0.35 m (a bed's side over an ottoman
# beside it) and 0.64 m (a china cabinet's front over a chair before it): these were merged
# by adjacency before. 0.15 m is twice the 10-90 spread of Kinect v1 noise on a level
# surface at 4 m (2.56 x 23 mm), assumed.
TOP_CELL_M = 0.05
TOP_SPREAD_M = 0.15
# ... or the other's points in those cells run on into the piece's height range (one surface
# that the image cut: a shelf unit's face, a flight's steps): the nearest 5 % of them come
# within CONTINUOUS_M of it. Measured as above: the ottoman and the chair lie 0.22 and 0.29 m
# below the faces over them; the pieces of one bookshelf, wardrobe, night stand or stool on
# rendered rooms 910000-910059 and 920000-920059 mostly 0.0-0.03 m. 0.1 m is assumed between.
CONTINUOUS_M = 0.10
# ... or the other's points over it lie in the same vertical face: their median distance from
# the camera (top view) within SAME_FACE_M of the piece's. Measured: 9 of the 12 pieces of
# one bookshelf, wardrobe, desk or bench on rendered rooms 910000-910059 and 920000-920059
# that the rules above leave apart lie 0.00-0.03 m off the face over them (the rule takes
# extra pieces there from 0.23 / 0.17 to 0.20 / 0.15 per object). On the real frames the
# ottoman lies 0.06 m off the bed's side (kept apart); the chair before nyu's china cabinet
# 0.029 m off its front, so it is joined to it again: the rule cannot tell those apart.
# 0.03 m is the rendered pieces' range, about two Kinect v1 sigmas at 3 m.
SAME_FACE_M = 0.03
# The steps of one flight: a piece whose bottom is this far off the floor (it stands on
# something: a flight's upper treads, seen apart from its lower ones past a riser's edge)
# and whose footprint comes within FLIGHT_GAP_M of a flight's (its treads found) joins it.
# 0.3 m is two risers; 0.25 m is about one tread (IRC R311.7.5.2: >= 254 mm).
LIFT_M = 0.3
FLIGHT_GAP_M = 0.25
# Lower than this is floor: the raw mode's floor-clutter height (synthesis.raw_pins: 5 cm),
# twice the Kinect v1 sigma at 4 m (23 mm).
MIN_OBJECT_HEIGHT_M = 0.05
# A fragment: a piece of fewer pixels than segment()'s min_pixels (kept there for its surface,
# far away: SegmentParams.min_area_m2) within FRAGMENT_GAP_M of a larger piece (top view) is
# dropped, as that minimum alone drops it; apart from all larger pieces it is an object of
# its own (a stool at 3.5 m). Measured on rendered rooms 920000 and 970000 (60
# each): of such pieces, 19 of the 21 on an object another piece holds lay 0.00-0.25 m from
# a larger piece of the same object (a leg, a toilet's tank, a shelf's end), the objects
# they alone found 0.33 m or more from any larger piece. 0.25 m is FLIGHT_GAP_M, a tread.
FRAGMENT_PX = SegmentParams().min_pixels
FRAGMENT_GAP_M = 0.25


@dataclass(frozen=True)
class MergeResult:
    """The new segmentation and its segments' features, and for each old segment id its
    new id (-1: dropped)."""

    segmentation: Segmentation
    segments: list[SegmentFeatures]
    new_id: np.ndarray
    merged: int  # pieces joined to another
    dropped: int  # floor remnants and fragments removed


def join_features(parts: list[SegmentFeatures], new_id: int, t: FeatureThresholds) -> SegmentFeatures:
    """One segment's features from its pieces' (no second pass over the frame): counts add,
    the centroid is the count-weighted mean, the footprint the hull of the pieces' hulls,
    the height the percentile over the pieces' points, each piece weighted by its count."""
    if len(parts) == 1:
        f = parts[0]
        return SegmentFeatures(new_id, f.n_points, f.height_m, f.min_y_m, f.area_m2, f.footprint_m,
                               f.centroid_m, f.height_class, f.area_class, f.points)
    n = np.array([f.n_points for f in parts], dtype=np.float64)
    centroid = (np.stack([f.centroid_m for f in parts]) * n[:, None]).sum(axis=0) / n.sum()
    hull_pts = np.concatenate([np.asarray(f.footprint_m).reshape(-1, 2) for f in parts])
    hull, area = footprint(hull_pts[:, 0], hull_pts[:, 1])
    # the points: each piece's share of the budget, as its share of the true count
    budget = t.max_points
    pts = []
    for f, k in zip(parts, n, strict=True):
        take = max(1, int(round(budget * k / n.sum())))
        step = max(1, -(-len(f.points) // take))
        pts.append(f.points[::step])
    points = np.concatenate(pts).astype(np.float32, copy=False)
    # height: the percentile over those points, which stand for the pieces in proportion
    # to their true counts (as compute_features takes it over its strided subset)
    height = float(percentile(points[:, 1], t.height_percentile))
    return SegmentFeatures(
        id=new_id, n_points=int(n.sum()), height_m=height, min_y_m=min(f.min_y_m for f in parts), area_m2=area,
        footprint_m=hull, centroid_m=centroid, height_class=size_class(height, t.height_m),
        area_class=size_class(area, t.area_m2), points=points,
    )


def _hull(f: SegmentFeatures) -> np.ndarray:
    return np.asarray(f.footprint_m, dtype=np.float32).reshape(-1, 2)


def _area(h: np.ndarray) -> float:
    return float(cv2.contourArea(h)) if len(h) >= 3 else 0.0


def _overlap(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 3 or len(b) < 3:
        return 0.0
    inter, _ = cv2.intersectConvexConvex(a, b)
    return float(inter)


@dataclass(frozen=True)
class _Poly:
    """A footprint hull with what the gap tests need of it, made once per segment (a hull
    meets up to every other segment: the real Kinect frame's 11 segments make ~80 pairs,
    and on hulls of ~10-15 vertices the per-call set-up was most of the cost)."""

    v: np.ndarray  # (k, 2) float32 vertices, for cv2
    x: np.ndarray  # float64 vertex coordinates
    y: np.ndarray
    dx: np.ndarray  # each edge: the next vertex less this one
    dy: np.ndarray
    dd: np.ndarray  # squared edge lengths, at least 1e-18 (a zero edge divides by that)

    @classmethod
    def of(cls, hull: np.ndarray) -> _Poly:
        a = hull.astype(np.float64)
        x, y = a[:, 0], a[:, 1]
        dx = np.concatenate([x[1:], x[:1]]) - x
        dy = np.concatenate([y[1:], y[:1]]) - y
        return cls(hull, x, y, dx, dy, np.maximum(dx * dx + dy * dy, 1e-18))


def _point_to_edges(p: _Poly, poly: _Poly) -> float:
    """Smallest distance from any vertex of ``p`` to the closed polyline ``poly``.

    Written per coordinate: numpy sums two values along an axis as x + y, so these are the
    float64 operations of the (m, k, 2) form, ``clip(sum(rel * d) / |d|^2, 0, 1)``, without
    its reductions over an axis of two; the vertices, edges and squared lengths come made."""
    rx, ry = p.x[:, None] - poly.x, p.y[:, None] - poly.y  # (m, k): from each vertex to each point
    t = np.minimum(np.maximum((rx * poly.dx + ry * poly.dy) / poly.dd, 0.0), 1.0)
    ex, ey = rx - t * poly.dx, ry - t * poly.dy
    return float(np.sqrt((ex * ex + ey * ey).min()))


def _distance(a: _Poly, b: _Poly) -> float:
    """Gap between two convex footprints (0 when they overlap): for convex polygons the
    nearest points include a vertex of one of them."""
    if len(a.v) == 0 or len(b.v) == 0:
        return np.inf
    if len(a.v) >= 3 and len(b.v) >= 3 and _overlap(a.v, b.v) > 0:
        return 0.0
    return min(_point_to_edges(a, b), _point_to_edges(b, a))


def _pair_distances(polys: list[_Poly], ia: np.ndarray, ib: np.ndarray, overlaps: np.ndarray) -> np.ndarray:
    """:func:`_distance` of the pairs (polys[ia[p]], polys[ib[p]]) at once (``overlaps``:
    each pair's :func:`_overlap`, made already): the float64 operations of
    :func:`_point_to_edges` on the hulls' vertices and edges padded to one size (each hull
    padded once), the padding left out of the minimum, so the same numbers bit for bit
    (tests/test_merge.py), in a few dozen numpy calls instead of ~20 a pair (the real
    Kinect frame's merge tests ~48 pairs)."""
    out = np.full(len(ia), np.inf)
    if len(ia) == 0:
        return out
    n = np.array([len(q.x) for q in polys])
    k = max(1, int(n.max()))
    planes = {f: np.zeros((len(polys), k)) for f in ("x", "y", "dx", "dy")}
    planes["dd"] = np.ones((len(polys), k))
    for r, q in enumerate(polys):
        for f, arr in planes.items():
            arr[r, : n[r]] = getattr(q, f)
    valid = np.arange(k)[None, :] < n[:, None]

    def to_edges(pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
        rx = planes["x"][pa][:, :, None] - planes["x"][pb][:, None, :]
        ry = planes["y"][pa][:, :, None] - planes["y"][pb][:, None, :]
        dx, dy, dd = (planes[f][pb][:, None, :] for f in ("dx", "dy", "dd"))
        t = np.minimum(np.maximum((rx * dx + ry * dy) / dd, 0.0), 1.0)
        ex, ey = rx - t * dx, ry - t * dy
        d2 = ex * ex + ey * ey
        d2[~(valid[pa][:, :, None] & valid[pb][:, None, :])] = np.inf
        return np.sqrt(d2.min(axis=(1, 2)))

    ia, ib = np.asarray(ia), np.asarray(ib)
    full = (n[ia] > 0) & (n[ib] > 0)
    if full.any():
        sa, sb = ia[full], ib[full]
        out[full] = np.minimum(to_edges(sa, sb), to_edges(sb, sa))
    out[(n[ia] >= 3) & (n[ib] >= 3) & (np.asarray(overlaps) > 0)] = 0.0
    return out


def _box_gaps(boxes: np.ndarray) -> np.ndarray:
    """Lower bounds of the gaps between footprints: the gaps of their bounding boxes (n, 4:
    x0, z0, x1, z1; float32), every pair at once, [i, j] for boxes i and j. The float32
    differences and hypot of the pair-by-pair form ``hypot(max(a0 - b2, b0 - a2, 0), ...)``
    (one call for the ~80 pairs of the real Kinect frame, against ~10 us a pair)."""
    a, b = boxes[:, None, :], boxes[None, :, :]
    zero = np.float32(0.0)
    gx = np.maximum(np.maximum(a[..., 0] - b[..., 2], b[..., 0] - a[..., 2]), zero)
    gz = np.maximum(np.maximum(a[..., 1] - b[..., 3], b[..., 1] - a[..., 3]), zero)
    return np.hypot(gx, gz)


def _stacked(a: SegmentFeatures, b: SegmentFeatures) -> bool:
    """Height ranges one above the other, or one within the other."""
    a0, a1 = a.min_y_m, a.height_m
    b0, b1 = b.min_y_m, b.height_m
    apart = b0 >= a1 - STACK_SLACK_M or a0 >= b1 - STACK_SLACK_M
    within = (b0 >= a0 - STACK_SLACK_M and b1 <= a1 + STACK_SLACK_M) or (
        a0 >= b0 - STACK_SLACK_M and a1 <= b1 + STACK_SLACK_M
    )
    return apart or within


def _like(area_a: float, area_b: float) -> bool:
    """Footprints of like size: the smaller at least LIKE_SIZED of the larger."""
    small, large = sorted((area_a, area_b))
    return small >= LIKE_SIZED * large


def _stands_on(a: SegmentFeatures, b: SegmentFeatures) -> bool:
    """One of the two starts where the other ends (its foot at the other's height, within
    STACK_SLACK_M) and off the floor (LIFT_M): stacked one on the other, not side by side
    on the floor, nor a chair over what a wrong floor plane left of the floor under it
    (a given pose 5 cm too high on the real Kinect frame: test_pipeline)."""
    lo, hi = (a, b) if a.height_m <= b.height_m else (b, a)
    return hi.min_y_m >= max(lo.height_m - STACK_SLACK_M, LIFT_M)


def _cells(f: SegmentFeatures) -> np.ndarray:
    """Top-view cell keys (int64) of a segment's points."""
    pts = np.asarray(f.points)
    # column by column: the same float divisions and floors as on the (N, 2) copy of x and z
    kx, kz = (np.floor(pts[:, c] / TOP_CELL_M).astype(np.int64) for c in (0, 2))
    kx *= 1_000_003
    kx += kz
    return kx


class _Memo:
    """What :func:`_part_of` reads of each segment, made once per :func:`merge_pieces` call
    (one large segment meets several tiny pieces: on the real Kinect frame 9 tests a frame,
    4 of them on a segment met before): its top-view cell keys, their unique values and
    each point's top-view distance from the camera. The same arrays as made per test."""

    def __init__(self) -> None:
        self._d: dict[tuple[str, int], np.ndarray] = {}

    def get(self, what: str, f: SegmentFeatures) -> np.ndarray:
        key = (what, f.id)
        if key not in self._d:
            if what == "cells":
                v = _cells(f)
            elif what == "unique":
                v = np.unique(self.get("cells", f))
            else:  # "range"
                pts = np.asarray(f.points)
                v = np.hypot(pts[:, 0], pts[:, 2])
            self._d[key] = v
        return self._d[key]


def _in_keys(x: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``np.isin(x, keys)`` for sorted unique ``keys``: only the values within the keys'
    range are looked up (a piece's few cells against a large segment's points: most lie
    outside; the same booleans)."""
    if keys.size == 0:
        return np.zeros(x.shape, dtype=bool)
    m = (x >= keys[0]) & (x <= keys[-1])
    idx = np.flatnonzero(m)
    if idx.size:  # a binary search among the keys (np.isin's set-up cost more than its work)
        xs = x[idx]
        at = np.searchsorted(keys, xs)  # within the range: at < keys.size
        m[idx] = keys[at] == xs
    return m


def _part_of(a: SegmentFeatures, b: SegmentFeatures, memo: _Memo | None = None) -> bool:
    """Evidence that the tiny piece ``b`` belongs to ``a``: it stands on ``a`` (its bottom at
    ``a``'s top), ``a`` runs on into it in the same top-view cells, or a level part of ``a``
    lies over it (a top over a leg). ``memo``: the segments' cells and ranges, kept between
    the tests of one merge (segment ids must then name one segment each)."""
    if b.min_y_m >= a.height_m - STACK_SLACK_M:
        return True
    memo = _Memo() if memo is None else memo
    over = _in_keys(memo.get("cells", a), memo.get("unique", b))
    if not over.any():
        return False
    y = np.asarray(a.points)[over, 1]
    apart = np.maximum(np.maximum(b.min_y_m - y, y - b.height_m), 0.0)
    if float(percentile(apart, 5)) <= CONTINUOUS_M:
        return True
    # the same face: the other's points over the piece lie as far from the camera as the
    # piece (a shelf unit's or wardrobe's front that the image cut in two; see SAME_FACE_M)
    if abs(float(median(memo.get("range", a)[over])) - float(median(memo.get("range", b)))) <= SAME_FACE_M:
        return True
    return _level_over(y, b)


def _level_over(y: np.ndarray, b: SegmentFeatures) -> bool:
    """The heights ``y`` of the other's points in ``b``'s top-view cells make a level part
    over ``b`` (a top): those above it spread over at most TOP_SPREAD_M (10th-90th)."""
    y = y[y > b.height_m - STACK_SLACK_M]
    if len(y) == 0:
        return False
    lo, hi = percentile(y, [10, 90])
    return bool(hi - lo <= TOP_SPREAD_M)


def _under_top(a: SegmentFeatures, b: SegmentFeatures, ov: float, memo: _Memo) -> bool:
    """``b`` lies nested under a top ``a``: its footprint at least NESTED inside ``a``'s
    (``ov``, of ``b``'s area), the points of ``a`` over it all above it (the nearest 5 %,
    as CONTINUOUS_M reads them: ``a`` may hold legs elsewhere, not beside ``b``) and a
    level part of ``a`` over it (a table's top over the piece its legs make, whatever that
    piece's size), and ``b`` has no level surface of its own (LEVEL_SHARE)."""
    if ov < NESTED:
        return False
    # a level surface of its own (a seat, a stool's top, a swivel chair's base): an object
    # under the top, not what holds it up (see LEVEL_SHARE)
    y = np.asarray(b.points)[:, 1]
    if len(y) == 0 or float(np.mean(y >= b.height_m - LEVEL_BAND_M)) >= LEVEL_SHARE:
        return False
    over = _in_keys(memo.get("cells", a), memo.get("unique", b))
    if not over.any():
        return False
    ya = np.asarray(a.points)[over, 1]
    if float(percentile(ya, 5)) < b.height_m - STACK_SLACK_M:
        return False  # a runs down beside b (a chair's back behind a table's edge)
    return _level_over(ya, b)


def _on_top(a: SegmentFeatures, b: SegmentFeatures, ov: float) -> bool:
    """``b`` lies on ``a`` within its footprint (NESTED): a bookshelf's top board above its
    body's 90th-percentile height, flat, so not a tiny upright part; a like-sized piece on
    top joins as stacked already."""
    return ov >= NESTED and b.min_y_m >= a.height_m - STACK_SLACK_M


def _beyond(a: SegmentFeatures, b: SegmentFeatures) -> bool:
    """``b`` lies farther from the camera than ``a`` (top view) and starts above its foot."""
    ra = float(np.hypot(a.centroid_m[0], a.centroid_m[2]))
    rb = float(np.hypot(b.centroid_m[0], b.centroid_m[2]))
    return rb > ra and b.min_y_m > a.min_y_m + RISER_M[0]


def _first_step(c: SegmentFeatures, m: SegmentFeatures) -> bool:
    """``c`` could be the first step in front of a flight piece ``m``: nearer the camera,
    standing on the floor (its foot under half the least riser) and one riser high (RISER_M,
    building codes; the lower bound half the least riser, as the foot). No value tuned:
    measured on rendered rooms 910000, 920000 and 940000-980000 (60 each), it joined one
    flight's first step (940044) and changed nothing else."""
    rc = float(np.hypot(c.centroid_m[0], c.centroid_m[2]))
    rm = float(np.hypot(m.centroid_m[0], m.centroid_m[2]))
    return rc < rm and c.min_y_m < RISER_M[0] / 2 and RISER_M[0] / 2 <= c.height_m <= RISER_M[1]


def relabel(labels: np.ndarray, new_id: np.ndarray) -> np.ndarray:
    """(H, W) int32: each pixel's label ``k`` (>= 0) replaced by ``new_id[k]``, -1 kept.

    Up to 254 segments the labels plus one fit a byte, and cv2's 256-entry table lookup
    over those bytes is ~2.5 x faster than numpy's take of the int32 labels (0.31 against
    0.78 ms on a VGA frame, measured here); more segments take numpy's take. The same
    labels either way."""
    if len(new_id) <= 254:
        table = np.full(256, -1, dtype=np.int32)
        table[1 : 1 + len(new_id)] = new_id
        shifted = np.empty(labels.shape, dtype=np.uint8)
        np.add(labels, 1, out=shifted, casting="unsafe")  # -1 -> 0 (the table's -1)
        return cv2.LUT(shifted, table)
    # unlabelled (-1) takes the table's last entry (-1): no shifted copy of the frame
    return np.concatenate([new_id, [-1]]).astype(np.int32).take(labels)


def _hull_boxes(live: list[SegmentFeatures], hulls: dict[int, np.ndarray]) -> np.ndarray:
    """(n, 4) float32 top-view boxes (x0, z0, x1, z1) of the pieces' hulls; an empty hull's
    box is zeros, never read (its piece has no footprint to be near)."""
    box = np.zeros((len(live), 4), dtype=np.float32)
    for i, s in enumerate(live):
        if len(hulls[s.id]):
            box[i] = (*hulls[s.id].min(axis=0), *hulls[s.id].max(axis=0))
    return box


def _fragments(live: list[SegmentFeatures], hulls: dict[int, np.ndarray]) -> set[int]:
    """The ids of the pieces under FRAGMENT_PX pixels within FRAGMENT_GAP_M of a larger one."""
    small = [i for i, s in enumerate(live) if s.n_points < FRAGMENT_PX and len(hulls[s.id])]
    if not small:
        return set()
    box_gap = _box_gaps(_hull_boxes(live, hulls))  # lower bounds of the footprints' gaps
    out = set()
    for i in small:
        s = live[i]
        near = [o for j, o in enumerate(live) if o.n_points > s.n_points and len(hulls[o.id])
                and box_gap[i, j] <= FRAGMENT_GAP_M]
        if near:
            poly = _Poly.of(hulls[s.id])
            if any(_distance(poly, _Poly.of(hulls[o.id])) <= FRAGMENT_GAP_M for o in near):
                out.add(s.id)
    return out


def merge_pieces(
    segmentation: Segmentation,
    segments: list[SegmentFeatures],
    keep_apart: Iterable[int] = (),
    thresholds: FeatureThresholds | None = None,
) -> MergeResult | None:
    """Join the pieces of each object and drop floor remnants; None when nothing changes.

    ``keep_apart``: ids never merged nor dropped (stairwells, which lie below the floor).
    New ids are ordered by size, largest first, as :class:`Segmentation` promises.
    """
    keep = set(keep_apart)
    n = segmentation.n_segments
    parent = np.arange(n)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return int(i)

    drop = {s.id for s in segments if s.id not in keep and s.height_m < MIN_OBJECT_HEIGHT_M}
    live = [s for s in segments if s.id not in keep and s.id not in drop]
    hulls = {s.id: _hull(s) for s in live}
    fragments = _fragments(live, hulls)
    if fragments:
        drop |= fragments
        live = [s for s in live if s.id not in fragments]
    areas = {s.id: _area(hulls[s.id]) for s in live}
    merged = 0
    # each piece, smallest last, joins the larger piece it overlaps most (then the nearest)
    live.sort(key=lambda s: -s.n_points)
    box_gap = _box_gaps(_hull_boxes(live, hulls))
    flights: dict[int, bool] = {}
    memo = _Memo()

    def _is_flight(f: SegmentFeatures) -> bool:
        if f.id not in flights:
            # two treads stand at least two risers high (cheap test first)
            flights[f.id] = f.height_m >= 2 * RISER_M[0] and find_treads(f.points).flight
        return flights[f.id]

    # the pairs whose boxes come near enough, with their overlaps and gaps made at once
    # (as a Python loop over every pair, in the same order: each later piece j, each
    # earlier i; ~0.1 ms of scalar reads on the real Kinect frame's 91 pairs)
    has_hull = np.array([len(hulls[s.id]) > 0 for s in live], dtype=bool)
    close = (box_gap <= max(TOUCH_M, FLIGHT_GAP_M)) & has_hull[:, None] & has_hull[None, :]
    jj, ii = np.nonzero(np.tril(close.T, -1))  # row j, column i < j: row-major is that order
    near = list(zip(ii.tolist(), jj.tolist(), strict=True))
    inter = {ij: _overlap(hulls[live[ij[0]].id], hulls[live[ij[1]].id]) for ij in near}
    # the loop reads a pair's gap only where the later piece is tiny (below) or either piece
    # is off the floor (the flight tests): the gaps of those pairs alone (31 of the real
    # Kinect frame's 48), each pair's numbers its own (_pair_distances), so the same
    tiny_of = [areas[s.id] < SMALL_AREA_M2 and (s.height_m - s.min_y_m) >= np.sqrt(areas[s.id]) for s in live]
    lifted = [s.min_y_m >= LIFT_M for s in live]
    read = [(i, j) for i, j in near if tiny_of[j] or lifted[i] or lifted[j]
            or (_like(areas[live[i].id], areas[live[j].id]) and _stands_on(live[i], live[j]))]
    # the hulls of those pairs made once each (_Poly), numbered in the order first met
    at: dict[int, int] = {}
    for ij in read:
        for k in ij:
            at.setdefault(k, len(at))
    gaps = _pair_distances([_Poly.of(hulls[live[k].id]) for k in at], np.array([at[i] for i, _ in read], dtype=np.intp),
                           np.array([at[j] for _, j in read], dtype=np.intp), np.array([inter[ij] for ij in read]))
    gap_of = {ij: float(g) for ij, g in zip(read, gaps, strict=True)}
    for j, b in enumerate(live):
        best = None
        for i, a in enumerate(live[:j]):
            if (i, j) not in inter:
                continue
            small, large = sorted((areas[a.id], areas[b.id]))
            ov = inter[(i, j)] / small if small > 0 else 0.0
            # a tiny upright piece (taller than it is wide: a leg, a post, a tank) is a part;
            # a tiny flat one is a fragment of anything (a seat seen past a table's edge)
            tiny = areas[b.id] < SMALL_AREA_M2 and (b.height_m - b.min_y_m) >= np.sqrt(areas[b.id])
            like = _like(areas[a.id], areas[b.id])
            join = ov >= MIN_OVERLAP and _stacked(a, b) and (like or (tiny and _part_of(a, b, memo)))
            if not join and ov >= NESTED:
                # the smaller footprint nested in the larger, under its top or on it: of
                # either piece (the legs of a table seen from the front can hold more
                # pixels than its top)
                outer, inner = (a, b) if areas[b.id] <= areas[a.id] else (b, a)
                join = _under_top(outer, inner, ov, memo) or _on_top(outer, inner, ov)
            if not join and like and _stands_on(a, b) and gap_of.get((i, j), np.inf) <= TOUCH_M:
                # like-sized, one on the other, touching in top view though their hulls
                # overlap under MIN_OVERLAP: a hutch at the back of a dresser's top
                join = True
            dist = gap_of[(i, j)] if not join and tiny else None  # _distance, made for every pair at once
            gap = 0.0 if join else (dist if dist is not None else np.inf)
            if not join and gap <= TOUCH_M and not _part_of(a, b, memo):
                gap = np.inf  # beside it, not under its top nor on it: an object of its own
            if not join and gap > TOUCH_M and b.min_y_m >= LIFT_M and \
                    gap_of[(i, j)] <= FLIGHT_GAP_M:
                # the steps of one flight: a piece off the floor, beyond and above a flight's
                # treads, that its footprint reaches, is the flight's upper part
                join = _beyond(a, b) and _is_flight(a)
                gap = 0.0 if join else np.inf
            if not join and gap > TOUCH_M and a.min_y_m >= LIFT_M and \
                    gap_of[(i, j)] <= FLIGHT_GAP_M:
                # or the flight is the smaller piece: its upper part, seen whole past the last
                # riser the view shows, came out larger (rendered room 960056, RealSense: the
                # flight's upper half labelled on its own, below the threshold)
                join = _beyond(b, a) and _is_flight(b)
                gap = 0.0 if join else np.inf
            if join or gap <= TOUCH_M:
                key = (ov, -gap)
                if best is None or key > best[0]:
                    best = (key, a)
        if best is not None:
            ra, rb = root(best[1].id), root(b.id)
            if ra != rb:
                parent[rb] = ra
                merged += 1
    if not merged and not drop:
        return None
    present = {s.id for s in segments}
    group = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        if i in present and i not in drop:
            group[i] = root(i)
    return _regrouped(segmentation, segments, group, thresholds or FeatureThresholds(), merged, len(drop))


def _regrouped(segmentation: Segmentation, segments: list[SegmentFeatures], group: np.ndarray,
               t: FeatureThresholds, merged: int, dropped: int) -> MergeResult:
    """The segmentation and features with each old id ``i`` joined into ``group[i]`` (a
    root id; -1: dropped), renumbered by size, largest first, as Segmentation promises."""
    n = segmentation.n_segments
    sizes = np.asarray(segmentation.sizes) if segmentation.sizes is not None else None
    counts = np.zeros(n, dtype=np.int64)
    if sizes is not None and len(sizes) == n:
        np.add.at(counts, group[group >= 0], sizes[group >= 0])
    else:
        for s in segments:
            if group[s.id] >= 0:
                counts[group[s.id]] += s.n_points
    roots = sorted({int(g) for g in group if g >= 0}, key=lambda r: -counts[r])
    rank = {r: k for k, r in enumerate(roots)}
    new_id = np.array([rank[g] if g >= 0 else -1 for g in group], dtype=np.int64)
    labels = relabel(np.asarray(segmentation.labels), new_id)
    new_sizes = np.array([counts[r] for r in roots], dtype=np.int64)
    parts: dict[int, list[SegmentFeatures]] = {}
    for f in segments:
        if new_id[f.id] >= 0:
            parts.setdefault(int(new_id[f.id]), []).append(f)
    feats = [join_features(sorted(parts[k], key=lambda f: -f.n_points), k, t) for k in sorted(parts)]
    return MergeResult(
        segmentation=Segmentation(labels, segmentation.method, len(roots), new_sizes),
        segments=feats,
        new_id=new_id,
        merged=merged,
        dropped=dropped,
    )


def footprints_within(a: SegmentFeatures, b: SegmentFeatures, gap_m: float = FLIGHT_GAP_M) -> bool:
    """The two segments' top-view footprints (convex hulls) come within ``gap_m`` of each
    other (touching or overlapping: 0)."""
    return _distance(_Poly.of(_hull(a)), _Poly.of(_hull(b))) <= gap_m


def absorb_into_flights(
    segmentation: Segmentation,
    segments: list[SegmentFeatures],
    flights: Iterable[int],
    candidates: Iterable[int],
    thresholds: FeatureThresholds | None = None,
    pieces: dict[int, Iterable[int]] | None = None,
) -> MergeResult | None:
    """Join to each stair flight the pieces of its upper part; None when nothing changes.

    :func:`merge_pieces` joins a flight's upper steps only to a piece whose own treads make
    a flight; before classification nothing more is known. A noisy sensor blurs all but the
    first tread (RealSense at 2-3 m: rendered rooms 970000-970059 held 10 flights up in 21
    pieces), and the pipeline still calls the lowest piece stairs (the network sure, a first
    step seen), leaving the steps beyond it as pieces of their own, unlabelled. Here, after
    classification: ``flights`` are the ids labelled stairs going up, ``candidates`` the ids
    that may join one (the pipeline passes those left unlabelled: a piece labelled as
    furniture at the threshold is an object of its own). A candidate joins when it lies
    beyond a member of the flight and starts above that member's foot (:func:`_beyond`)
    with a top-view gap of at most FLIGHT_GAP_M, as in the merge; the flight grows one step
    at a time, so a chain of steps joins. ``pieces``: for a flight id, the ids whose treads
    make its flight together with its own (the pipeline's flight in pieces: its first step
    seen apart from the treads above it), joined to it outright, before the rest. Ids are
    renumbered by size as :class:`Segmentation` promises; ``new_id`` maps every old id."""
    by_id = {s.id: s for s in segments}
    flights = [i for i in flights if i in by_id]
    given = {f: [p for p in ps if p in by_id and p != f] for f, ps in (pieces or {}).items() if f in flights}
    joined_given = {p for ps in given.values() for p in ps}
    free = {i for i in candidates if i in by_id} - set(flights) - joined_given
    if not flights or not (free or joined_given):
        return None
    polys = {i: _Poly.of(_hull(by_id[i])) for i in {*flights, *free, *joined_given}}
    members = {f: [f] for f in flights}
    owner = {f: f for f in flights}  # the members' key each flight or given piece is in
    for f, ps in given.items():
        for p in ps:
            a, b = owner[f], owner.get(p)
            if b == a:
                continue
            moved = members.pop(b) if b is not None else [p]  # a flight: all of its members
            members[a].extend(moved)
            owner.update(dict.fromkeys(moved, a))
    grew = True
    while grew and free:
        grew = False
        for c in sorted(free, key=lambda i: -by_id[i].n_points):
            hit = next((f for f, ms in members.items() for m in ms
                        if (_beyond(by_id[m], by_id[c]) or _first_step(by_id[c], by_id[m]))
                        and _distance(polys[m], polys[c]) <= FLIGHT_GAP_M), None)
            if hit is not None:
                members[hit].append(c)
                free.discard(c)
                grew = True
    if all(len(ms) == 1 for ms in members.values()):
        return None
    group = np.full(segmentation.n_segments, -1, dtype=np.int64)
    for s in segments:
        group[s.id] = s.id
    for f, ms in members.items():
        group[ms] = f
    joined = sum(len(ms) - 1 for ms in members.values())
    return _regrouped(segmentation, segments, group, thresholds or FeatureThresholds(), joined, 0)

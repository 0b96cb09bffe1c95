"""Geometric features of each segment: height, footprint, area, centroid, size classes.

Following the seed paper: height is the 90th percentile of the points' heights above the
floor ("instead of the 100th to avoid potential outliers"); the footprint is the convex
hull of the points projected on the floor, its area the occupied area. Each segment also
gets a height class and an area class (0 small, 1 medium, 2 large) from
:class:`FeatureThresholds`, which the synthesis maps to pin levels 3/4/5.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from semsynth.errors import InputError
from semsynth.perception.segment import Segmentation


@dataclass(frozen=True)
class FeatureThresholds:
    """Class boundaries: a value below the first is class 0, below the second class 1, else 2.

    The paper gives examples, not numbers: "dressers are represented by the 3rd class
    regarding the height, night-stands by the 2nd"; "beds are generally a large object
    (3rd class regarding the occupied area), chairs have small surface (1st class) and
    benches and sofas are medium objects (2nd class)". The numbers put those examples on
    the right side (typical sizes from Neufert, Architects' Data):

    * height 0.45 m: below seat height (stools, ottomans, low tables, a stair step) is
      low; 0.85 m: night stands (0.55-0.65 m), tables (0.72-0.76 m) and seats are
      medium, dressers (0.85-1.3 m), wardrobes, shelves and a chair's back (0.8-0.9 m)
      are tall.
    * area 0.4 m^2: a chair (0.45 x 0.5 m = 0.23 m^2) is small; 1.5 m^2: a bench
      (1.2 x 0.4 m = 0.5 m^2) or a sofa (2.0 x 0.9 m = 1.8 m^2 whole, its visible part
      from the front is less) is medium, a bed (2.0 x 1.4 m = 2.8 m^2) is large. From a
      single view only the seen part of a footprint counts, hence the generous bounds.
    """

    height_m: tuple[float, float] = (0.45, 0.85)
    area_m2: tuple[float, float] = (0.4, 1.5)
    height_percentile: float = 90.0  # the paper's 90th percentile
    # At most this many points are kept in SegmentFeatures.points (an evenly strided
    # subset): the classifier samples 2,048 (PointNet, paper) and copying every pixel of
    # a wall would cost time for nothing. n_points stays the true count. The height
    # percentile is taken over the same subset (its rank error is ~1/sqrt(20000)).
    max_points: int = 20000
    # Features are measured on every step-th row and column (a quarter of the pixels at
    # 2): the 90th percentile, the centroid and the footprint do not need all 10^5 points
    # of a wall, and the stage must fit 3 ms. Hull vertices move by at most one pixel
    # spacing (4 mm at 2.5 m), min_y by as much. Segments with fewer than min_sampled
    # points on that grid are measured on all their pixels. n_points is always the
    # full-resolution count.
    step: int = 2
    min_sampled: int = 64

    def __post_init__(self) -> None:
        for name in ("height_m", "area_m2"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
                raise InputError(f"threshold {name} must be two increasing non-negative numbers, got {lo}, {hi}")


@dataclass
class SegmentFeatures:
    """Geometric description of one segment, all in the ground frame (m)."""

    id: int
    n_points: int
    height_m: float  # 90th percentile of y
    min_y_m: float
    area_m2: float  # area of the footprint
    footprint_m: np.ndarray  # (M, 2) [x, z] convex hull, counter-clockwise seen from above
    centroid_m: np.ndarray  # (3,) mean point
    height_class: int
    area_class: int
    points: np.ndarray  # (N, 3) float32, N <= max_points

    def to_dict(self) -> dict:
        return {
            "id": self.id, "n_points": self.n_points, "height_m": self.height_m, "min_y_m": self.min_y_m,
            "area_m2": self.area_m2, "footprint_m": self.footprint_m.tolist(),
            "centroid_m": self.centroid_m.tolist(), "height_class": self.height_class,
            "area_class": self.area_class,
        }


def size_class(value: float, bounds: tuple[float, float]) -> int:
    """0, 1 or 2 by the two class boundaries."""
    return int(value >= bounds[0]) + int(value >= bounds[1])


def footprint(x: np.ndarray, z: np.ndarray, cell_m: float = 0.005) -> tuple[np.ndarray, float]:
    """Convex hull (M, 2) [x, z] of floor-plane points and its area (0 for degenerate sets).

    Exact hulls of 10^5 points cost ~15 ms (cv2, measured here), so the points are first
    binned on a ``cell_m`` grid and only the leftmost and rightmost cell of every grid row
    enter the hull, as cell centres: every vertex lies within one cell (5 mm, half the
    authors' voxel) of a true one, the area within about perimeter x cell / 2 (~2 % for
    a chair). Up to 1,000 points take the exact hull.
    """
    x = np.asarray(x, dtype=np.float32)
    z = np.asarray(z, dtype=np.float32)
    if x.size == 0:
        return np.zeros((0, 2)), 0.0
    # few points (cv2's hull of 500 points: 9 us, the grid: 50 us): the plain hull
    cand = np.stack([x, z], axis=1) if x.size <= 1000 else _row_ends(x, z, cell_m)
    hull = cv2.convexHull(cand.reshape(-1, 1, 2)).reshape(-1, 2)
    area = float(cv2.contourArea(hull.reshape(-1, 1, 2))) if len(hull) >= 3 else 0.0
    return hull.astype(np.float64), area


def _row_ends(x: np.ndarray, z: np.ndarray, cell_m: float) -> np.ndarray:
    """The centres of the leftmost and rightmost occupied ``cell_m`` cell of every grid row
    (rows along z) of float32 floor points, the hull's candidates (:func:`footprint`); all
    the points where the grid would be huge (> 4e6 cells: stray points far apart; the rule
    of the occupancy grid this replaces, kept so that the hulls stay the same).

    Each row's ends are the least and greatest cell column of its points (np.minimum.at /
    maximum.at), not a scan of an occupancy grid: the same cells, measured here 0.24 -> 0.19
    ms for 15,000 points over 1.7 x 0.5 m and 1.9 -> 0.4 ms for 60,000 over 3 x 3 m."""
    x0, z0 = x.min(), z.min()
    inv = np.float32(1.0 / cell_m)
    cx = ((x - x0) * inv).astype(np.int32)
    cz = ((z - z0) * inv).astype(np.int32)
    nx, nz = int(cx.max()) + 1, int(cz.max()) + 1
    if nx * nz > 4_000_000:
        return np.stack([x, z], axis=1)
    left = np.full(nz, nx, dtype=np.int32)
    right = np.full(nz, -1, dtype=np.int32)
    np.minimum.at(left, cz, cx)
    np.maximum.at(right, cz, cx)
    rows = np.flatnonzero(right >= 0)
    half = np.float32(cell_m / 2)
    zz = np.concatenate([rows, rows]).astype(np.float32) * np.float32(cell_m) + z0 + half
    xx = np.concatenate([left[rows], right[rows]]).astype(np.float32) * np.float32(cell_m) + x0 + half
    return np.stack([xx, zz], axis=1)


def compute_features(
    points_ground: np.ndarray,
    segmentation: Segmentation,
    thresholds: FeatureThresholds | None = None,
) -> list[SegmentFeatures]:
    """Features of every segment of ``segmentation`` (ids = its labels), in label order."""
    t = thresholds or FeatureThresholds()
    labels = np.asarray(segmentation.labels)
    if (points_ground.ndim != 3 or points_ground.shape[2] != 3
            or points_ground.shape[:2] != labels.shape):
        raise InputError(f"points {points_ground.shape} do not match labels {labels.shape}")
    full = labels.ravel()
    if full.size == 0 or full.max() < 0:
        return []
    if full.min() < -1:
        raise InputError("segment labels must be -1 (none) or 0, 1, 2, ...")
    n_labels = int(full.max()) + 1
    # true counts: labelled pixels with a reading (segment() labels no others and
    # counted them already)
    sizes = getattr(segmentation, "sizes", None)
    if sizes is not None and len(sizes) == n_labels:
        n_true = np.asarray(sizes, dtype=np.int64)
    elif n_labels + 1 <= 256:  # one masked cv2 histogram (~0.5 ms here, numpy ~1.6 ms)
        finite = np.isfinite(points_ground[..., 1])
        key = (full + 1).astype(np.uint8).reshape(1, -1)
        hist = cv2.calcHist([key], [0], finite.view(np.uint8).reshape(1, -1), [n_labels + 1], [0, n_labels + 1])
        n_true = hist.ravel().astype(np.int64)[1:]
    else:
        finite = np.isfinite(points_ground[..., 1])
        n_true = np.bincount(np.where(finite.ravel(), full + 1, 0), minlength=n_labels + 1)[1:]
    s = max(1, int(t.step))
    pts, counts = _grouped(np.ascontiguousarray(points_ground), labels, n_true.size, s)
    # a segment too thin to survive the decimation is measured on all its pixels
    small = np.flatnonzero((n_true > 0) & (counts < t.min_sampled))
    if s > 1 and small.size:
        keep = ~np.isin(np.repeat(np.arange(counts.size), counts), small)
        extra = np.isin(labels, small) & np.isfinite(points_ground[..., 1])
        xl = labels[extra]
        order = np.argsort(xl, kind="stable")
        lab = np.concatenate([np.repeat(np.arange(counts.size), counts)[keep], xl[order]])
        allp = np.concatenate([pts[keep], points_ground[extra][order]])
        order = np.argsort(lab, kind="stable")
        pts, counts = allp[order], np.bincount(lab, minlength=counts.size)
    if pts.shape[0] == 0:
        return []
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    # the footprints read x and z contiguous: one copy of each column, not a pass over
    # strided memory per segment (~0.03 ms less a large segment's hull; the same values)
    xc, zc = np.ascontiguousarray(x), np.ascontiguousarray(z)
    present = np.flatnonzero(counts)
    starts = (np.cumsum(counts) - counts)[present]
    cent = np.stack([np.add.reduceat(c, starts, dtype=np.float64) for c in (x, y, z)], axis=1)
    cent /= counts[present][:, None]
    min_y = np.minimum.reduceat(y, starts)
    out: list[SegmentFeatures] = []
    for j, k in enumerate(present):
        n = int(counts[k])
        a, b = int(starts[j]), int(starts[j]) + n
        step = -(-n // t.max_points)  # a strided subset keeps the spatial spread
        height = _percentile(y[a:b:step], t.height_percentile)
        hull, area = footprint(xc[a:b], zc[a:b])
        out.append(SegmentFeatures(
            id=int(k), n_points=int(n_true[k]), height_m=height, min_y_m=float(min_y[j]), area_m2=area,
            footprint_m=hull, centroid_m=cent[j],
            height_class=size_class(height, t.height_m), area_class=size_class(area, t.area_m2),
            # a view into this call's own array (nothing else holds it), copied only
            # when strided
            points=pts[a:b] if step == 1 else pts[a:b:step].copy(),
        ))
    return out


def _count(keys: np.ndarray, n: int) -> np.ndarray:
    """np.bincount(keys, minlength=n) for keys in 0..n-1; cv2.calcHist on uint8 when
    n <= 256 (0.1 ms for a 640 x 480 frame here, against 0.4 ms)."""
    if n <= 256:
        u8 = np.ascontiguousarray(keys, dtype=np.uint8).reshape(1, -1)
        return cv2.calcHist([u8], [0], None, [n], [0, n]).ravel().astype(np.int64)
    return np.bincount(keys, minlength=n)


def _grouped(points: np.ndarray, labels: np.ndarray, n_labels: int, step: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Points with a reading and a label on every step-th row and column, grouped by
    label, and the count per label."""
    lab = labels[::step, ::step]
    wd = lab.shape[1]
    # numpy's stable sort is a radix sort for 8- and 16-bit keys (0.9 / 1.9 ms for a
    # 640 x 480 frame here, against ~10 ms for int32)
    if n_labels + 1 <= 256:
        # the labels plus one written as bytes in one pass over the strided grid (0..255:
        # the same keys as int32 plus one cast down; no int32 copy first)
        key = np.empty(lab.shape, dtype=np.uint8)
        np.add(lab, 1, out=key, casting="unsafe")  # 0 = unlabelled, sorts first
        key = key.ravel()
    else:
        key = lab.ravel() + 1
        if n_labels + 1 <= 32767:
            key = key.astype(np.int16)
    counts = _count(key, n_labels + 1)
    idx = np.argsort(key, kind="stable")[counts[0]:]
    if step > 1:  # indices into the full frame: no copy of the strided grid
        row = idx // wd  # and idx - row * wd for idx % wd: numpy's int64 % took 3 x a division here
        idx = row * (step * labels.shape[1]) + (idx - row * wd) * step
    pts = np.take(points.reshape(-1, 3), idx, axis=0).astype(np.float32, copy=False)  # 7x faster than [idx]
    counts = counts[1:]
    good = np.isfinite(pts[:, 1])
    if not good.all():  # labelled pixels without a reading (segment() never makes them)
        lab = np.repeat(np.arange(counts.size), counts)[good]
        pts = pts[good]
        counts = np.bincount(lab, minlength=counts.size)
    return pts, counts


def _percentile(v: np.ndarray, pct: float) -> float:
    """np.percentile's linear interpolation by partial sort (no full sort)."""
    n = v.size
    q = (n - 1) * pct / 100.0
    lo = int(np.floor(q))
    hi = min(lo + 1, n - 1)
    part = np.partition(v, [lo, hi]) if hi != lo else np.partition(v, lo)
    return float(part[lo] + (part[hi] - part[lo]) * (q - lo))

"""Walls as walls: the room's bounding walls found in top view and segmented on their own.

Furniture stands against walls (a sofa's back, a bed's head, a desk): in 3-D the two touch,
so the image-space segmentation joins them and the whole room comes out as one segment (a
real Kinect v2 frame, kv2_esanet_livingroom: corner sofa, coffee table and both walls in one
segment). A wall seen from inside a room is a vertical plane, a line in top view, with
points well above any furniture, and nothing behind it. :func:`wall_mask` finds such lines
(RANSAC in top view over the points above ``MIN_WALL_Y_M``) and marks every occupied pixel
within ``WALL_BAND_M`` of one, at any height; the pipeline segments those pixels apart from
the rest, so a wall stays a segment (it is drawn) but links nothing.

A wardrobe's or bookcase's front is also a tall vertical plane; it is no wall because the
wall behind it shows beyond it (above it and beside it): a line counts only when at most
``MAX_BEYOND`` of the occupied points lie behind it as seen from the camera. Where the wall
behind does not show (beyond the sensor's range, or above the view), the floor does: it
runs on past a cupboard's front beside the cupboard, never past a room's wall, so a line
also counts only when at most ``MAX_FLOOR_BEYOND`` of the floor's points lie behind it.
"""

from __future__ import annotations

import cv2
import numpy as np

from semsynth.perception.quantile import percentile

# Points this high above the floor are structure or tall furniture: above every table,
# chair, sofa, bed and dresser of the shape generators (1.4 m, Neufert ranges)
# plus a margin.
MIN_WALL_Y_M = 1.5
# RANSAC inlier distance in top view (m): 3 cm, about two Kinect v1 sigmas at 3 m (assumed).
INLIER_M = 0.03
# A wall shows at least this long a stretch of line (m) and this many pixels above
# MIN_WALL_Y_M on it (at full resolution): 1 m is wider than a door or a curtain panel
# (assumed).
MIN_WALL_LENGTH_M = 1.0
MIN_WALL_POINTS = 300
# Pixels within this of a wall line in top view are the wall's (m): a wall's own noise and
# a skirting board; a sofa's back against the wall loses its last few cm.
WALL_BAND_M = 0.06
# A wall has (almost) nothing behind it: at most this share of the occupied points lie more
# than WALL_BAND_M beyond the line (multipath and flying pixels leave a few; assumed).
MAX_BEYOND = 0.02
# ... and at most this share of the floor's points (when the floor is given). Measured on
# rendered rooms 910000-910059 and 920000-920059 (instance truth): the 97 lines kept on room
# walls have 0.000-0.001 of the floor beyond them, the 17 lines on furniture fronts
# 0.002-0.70 (12 of them over 0.05); the one front the MAX_BEYOND test kept (a wardrobe,
# 920043) has 0.22. On the real frames the walls of kv2_esanet_livingroom have 0.000-0.003
# and tum_open3d's cubicle partition 0.016. 0.05 is three times the partition's.
MAX_FLOOR_BEYOND = 0.05
# A camera sees at most the walls of one room corner and the far wall, plus a partition:
# 4 (chosen here from that geometry, not measured).
MAX_WALLS = 4
# RANSAC draws per wall: with a wall at >= 20 % of the high points, 64 two-point draws miss
# it with probability 0.96^64 < 0.1 % (standard RANSAC count, chosen here).
ITERATIONS = 64
# High points sampled for the line search (speed; the inlier count is taken on the sample;
# chosen here, not tuned).
MAX_SAMPLE = 2000
# lines are looked for on every 3rd row and column (a ninth of the points; the
# MIN_WALL_POINTS count is scaled to match)
SUB_STEP = 3


def _lines(xz: np.ndarray, rng: np.random.Generator, min_points: int) -> list[tuple[np.ndarray, float]]:
    """Up to MAX_WALLS lines (unit normal n, offset c: n . p = c) with their inliers removed
    one by one, each long and well supported."""
    out: list[tuple[np.ndarray, float]] = []
    pts = xz
    for _ in range(MAX_WALLS):
        if len(pts) < min_points:
            break
        i = rng.integers(0, len(pts), size=(ITERATIONS, 2))
        d = pts[i[:, 1]] - pts[i[:, 0]]
        norm = np.linalg.norm(d, axis=1)
        ok = norm > 0.2
        if not ok.any():
            break
        n = np.stack([-d[ok, 1], d[ok, 0]], axis=1) / norm[ok, None]
        c = (n * pts[i[ok, 0]]).sum(axis=1)
        dist = pts @ n.T  # |p . n - c| for every point and draw, in place (no temporaries)
        dist -= c
        np.abs(dist, out=dist)
        support = np.count_nonzero(dist < INLIER_M, axis=0)
        best = int(np.argmax(support))
        inl = dist[:, best] < INLIER_M
        if support[best] < min_points:
            break
        along = pts[inl] @ np.array([-n[best, 1], n[best, 0]])
        lo, hi = percentile(along, [2, 98])
        if hi - lo >= MIN_WALL_LENGTH_M:
            out.append((n[best], float(c[best])))
        pts = pts[~inl]
    return out


def wall_mask(points_g: np.ndarray, occupied: np.ndarray, seed: int = 0,
              floor: np.ndarray | None = None) -> np.ndarray:
    """(H, W) bool: the occupied pixels that lie on a wall (see the module docstring).

    ``floor``: the floor's pixels (the ground stage's mask), for the MAX_FLOOR_BEYOND test;
    None skips it. The lines are looked for on every SUB_STEP-th pixel (a wall holds
    thousands of pixels); the mask is decided on every pixel."""
    mask = np.zeros(occupied.shape, dtype=bool)
    sub_occ = np.ascontiguousarray(occupied[::SUB_STEP, ::SUB_STEP])
    if not sub_occ.any():
        return mask
    # the sub-grid's coordinates as contiguous planes: a 2-D mask picks from a plane ~4 x
    # faster than whole (x, y, z) rows from the interleaved cloud (0.7 ms on the real Kinect
    # frame, measured here); the same points in the same order
    sx, sy, sz = (np.ascontiguousarray(points_g[::SUB_STEP, ::SUB_STEP, c]) for c in range(3))
    sub_y = sy[sub_occ]
    xz_s = np.stack([sx[sub_occ], sz[sub_occ]], axis=1).astype(np.float64)
    high = xz_s[sub_y > MIN_WALL_Y_M]
    if len(high) < MIN_WALL_POINTS // (SUB_STEP * SUB_STEP):
        return mask
    rng = np.random.default_rng(seed)
    if len(high) > MAX_SAMPLE:
        high = high[rng.choice(len(high), MAX_SAMPLE, replace=False)]
    xz_f = None
    if floor is not None:
        sub_floor = np.ascontiguousarray(floor[::SUB_STEP, ::SUB_STEP]) & np.isfinite(sx)
        if sub_floor.any():
            xz_f = np.stack([sx[sub_floor], sz[sub_floor]], axis=1).astype(np.float64)
    kept = []
    for n, c in _lines(high, rng, MIN_WALL_POINTS // (SUB_STEP * SUB_STEP)):
        # the camera (origin) is on the near side: make n point away from it
        if c < 0:
            n, c = -n, -c
        if np.mean(xz_s @ n - c > WALL_BAND_M) > MAX_BEYOND:
            continue  # things behind it: a cupboard's front, not the room's wall
        if xz_f is not None and np.mean(xz_f @ n - c > WALL_BAND_M) > MAX_FLOOR_BEYOND:
            continue  # the floor runs on behind it: a front standing in the room
        kept.append((n, c))
    if not kept:
        return mask
    # x n0 + z n1 - c for every pixel in one cv2.transform pass over the interleaved cloud
    # (a 1 x 4 matrix) instead of numpy's five over the strided channels: wall_mask 2.41 ->
    # 2.20 ms on the real Kinect frame (one line; measured here, one thread, the same mask);
    # float32 either way, rounded differently in the last bit where cv2 fuses multiply-adds
    cloud = np.ascontiguousarray(points_g, dtype=np.float32)
    for n, c in kept:
        d = cv2.transform(cloud, np.array([[n[0], 0.0, n[1], -c]], dtype=np.float32))
        with np.errstate(invalid="ignore"):  # NaN where no reading: never on the wall
            np.abs(d, out=d)
            mask |= d <= np.float32(WALL_BAND_M)
    mask &= occupied
    return mask

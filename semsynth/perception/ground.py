"""Ground detection: DCGD (the paper's depth cuts) and a RANSAC plane baseline.

Both methods end the same way: a floor plane in the camera frame, then a per-pixel
decision by the signed height above that plane. Pixels near the plane are ground,
pixels far *below* it are holes (drop-offs, stairs going down: the floor can only be
seen below itself through an opening). What differs is how the plane is found.

DCGD (Zatout et al. 2019, the seed paper's ground detector), vectorised:

1. depth cuts every ``dz`` from ``z0`` to ``zf`` (the pass-through range);
2. on every cut and image column, the pixel of minimal height. At a fixed depth z and
   a fixed column the ray's x is fixed too, so the height above *any* floor the camera
   is not upside down over falls as the image row grows: the lowest pixel is the one
   with the largest camera y whatever the pitch and roll. The selection therefore needs
   no prior gravity estimate, which is what makes the pitched and rolled cases work;
3. every cut is split into sub-cuts at height jumps above ``h_err``; sub-cuts shorter
   than ``size_err`` columns are noise and dropped;
4. a sub-cut that is higher than each adjacent sub-cut it meets (a bump on the curve,
   "convex") is an object standing on the floor and is removed; the removal is
   repeated so that stacked bumps (a box on a box) go too. What is left ("concave")
   is the ground candidate set;
5. a small RANSAC over the candidates (normals within 60 deg of the camera's up axis,
   points far below a hypothesis counting against it) fixes the floor's orientation;
   among the planes parallel to it the level with the best support at a plausible
   camera height (0.5-2.5 m) is the floor (a large table top, a bathtub's bottom or a
   pit's bottom share the orientation), unless lower ground lines it on two opposite
   sides in the image (a bed or a bathtub filling the lower image: the ground runs on
   past it; see _raised_top); a least-squares fit on the pixels near it gives
   camera height, pitch and roll (:meth:`semsynth.perception.camera.Pose.from_floor_plane`).

The RANSAC baseline runs step 5 on all points instead of the DCGD candidates, with its
hypotheses drawn from the bottom quarter of the image.

The authors' code loops over cuts and columns in Python (~950 ms per frame, measured
on this project's real frame); here the cuts run on a decimated grid (every
``step``-th row and column) with array operations, and every full-resolution pixel is
then decided by the fitted plane.

A known pose (an IMU's pitch and roll plus the wearer's camera height) skips the
estimation: its floor plane is used as it is and ``estimated`` is False. A pose whose
height is NaN (pitch and roll known) gets only its height estimated. When no floor is
found the result has no pose and no plane; the rejected estimate is named in the
warning.

Known limit (benchmarks/ground_rooms.py, design rooms 950000-950359: 3 of 360 frames, 2
of them with under 1,700 floor pixels in view): a raised top that fills the lower image
out to its borders, with the floor seen past one side only (or two adjacent ones), still
wins: from one frame it is a camera standing at a drop, and taking the lower level then
would erase a real drop (pits and stairs down stay holes: see below_weight). The floor
around it then shows as a drop (a false alarm rather than a missed drop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from semsynth.errors import InputError
from semsynth.perception.camera import Camera, Pose
from semsynth.perception.quantile import median

# Kinect v1 axial noise: sigma_z = 1.425e-3 * z^2 (m), Khoshelham & Elberink 2012.
KINECT_SIGMA_COEFF = 1.425e-3


@dataclass(frozen=True)
class _CommonParams:
    """Settings shared by both methods: the range filter and the per-pixel decision."""

    # Pass-through filter on depth (m): the paper keeps 800-4000 mm.
    z_min_m: float = 0.8
    z_max_m: float = 4.0
    # A pixel is ground when |height above the plane| < tol_m + noise_k * sigma_h, where
    # sigma_h = sigma_coeff * z * d is the height noise of a floor pixel at depth z seen
    # from d above (see _decide). tol_m = h_err of the authors' code (20 mm), noise_k
    # = 2.5 sigma.
    tol_m: float = 0.02
    noise_k: float = 2.5
    sigma_coeff: float = KINECT_SIGMA_COEFF
    # A pixel is a hole when it lies more than hole_m + noise_k * sigma_h below the
    # plane; 0.08 m is half a stair riser (a standard riser is 0.15-0.18 m), so a step
    # down is a hole and floor noise is not.
    hole_m: float = 0.08
    # Plausibility of an estimated floor, else "no ground found": a camera worn on the
    # head or chest of a standing or wheelchair-seated adult or a child is 0.5-2.5 m
    # above the floor, pitched at most 45 deg down and rolled at most 10 deg (the
    # brief); the limits leave a margin. The height range also picks the floor among
    # parallel horizontal surfaces (see _best_level).
    min_height_m: float = 0.5
    max_height_m: float = 2.5
    min_pitch_deg: float = -30.0
    max_pitch_deg: float = 70.0
    max_roll_deg: float = 30.0
    # Fewest ground pixels (full resolution) for the ground to count as found: 0.5 % of
    # a 640 x 480 frame (a 17 x 17 cm patch facing the camera at 2.5 m); the real frame
    # shows ~21,000 floor pixels in its bottom strip.
    min_ground_pixels: int = 1500
    # Decimation of the grid the plane is estimated on (the per-pixel decision is at
    # full resolution): every 2nd row and column, 1/4 of the points.
    step: int = 2
    # RANSAC over candidate points: hypotheses, inlier distance (m), max sample size.
    ransac_iterations: int = 64
    ransac_threshold_m: float = 0.03
    ransac_max_points: int = 2000
    # Hypotheses (and parallel levels) lose below_weight per point lying more than
    # below_m under them: a wall or a table top taken for the floor has the floor below
    # it, a real floor only holes. No weight settles both hard cases, so the safe one
    # wins: with weight 1 a level camera over a 0.3 m pit took the pit bottom for the
    # floor (the drop-off vanishes: dangerous); with 0.25 the pit is right and 4 of 60
    # random sim frames take a large low box top for the floor (the floor around it
    # shows as a drop: a false alarm), against 2 of 60 with weight 1.
    below_m: float = 0.15
    below_weight: float = 0.25
    # A floor level must hold peak_ratio times the points of the levels peak_offset_m
    # above and below it (a wall seen at a known tilt spreads evenly over all levels).
    peak_offset_m: float = 0.10
    peak_ratio: float = 2.0
    # A level lined by lower ground on two opposite sides (near and far, or left and right)
    # is a raised top (a bed, a bathtub rim, a table), not the floor (see _raised_top): a side
    # counts when at least raised_side_share of the level's support lies on image lines
    # (columns for the far and near sides, rows for the left and right) with raised_min_px or
    # more pixels lower than below_m past the level's outermost pixel on that line. A floor
    # is lined on one side, or on two adjacent ones, along a drop. Measured on
    # benchmarks/ground_rooms.py's design rooms (seeds 950000-950359 and 60 pit rooms
    # 950500-950559: 420 frames, decimated grid, 2 pixels): the true floor's largest side
    # 0.29 (a pit's near side seen by a level Kinect v1), its second side at most 0.01; of
    # the 9 raised tops taken for the floor there, 6 had opposite sides of 0.27-1.0 (the
    # weaker of the two), the other 3 no opposite pair over 0.12. Nine pits 0.3-1.0 m deep
    # in a corner of the view (camera 1.2 m up, pitched 20-45 deg; one is a test) line the
    # floor on adjacent sides with up to 0.54 (far) and 0.26 (left). raised_tries: levels
    # tried, each below the last one rejected, before the frame has no floor.
    raised_side_share: float = 0.2
    raised_min_px: int = 2
    raised_tries: int = 3
    # The floor normal must be within this angle of the camera's up axis (-y): pitch
    # 45 deg plus roll 10 deg is about 46 deg, so 60 deg keeps walls (90 deg) out.
    max_tilt_deg: float = 60.0
    # Band around the RANSAC plane whose pixels feed the final least-squares fit (m);
    # measured here on the real frame (its floor spans only z = 2.0-2.5 m, so height and
    # pitch trade off): bands of 0.03 / 0.04 / 0.05 m give DCGD heights of 0.84 / 0.86 /
    # 0.87 m against the 0.89 m of the data's README; sim frames stay within 5 mm.
    fit_band_m: float = 0.05
    # Drop ground pixels on rising surfaces (see _drop_vertical): compare with the pixel
    # vertical_rows up; a vertical face rises rows * z / fy, vertical_frac of that counts,
    # and the rise must beat vertical_noise_k sigma of two floor pixels' height noise.
    # Measured here on sim rooms, level camera, exact / noisy: ground IoU 0.92 / 0.92
    # without, 0.92 / 0.94 with 4 rows (a face's rise over 4 rows is under the noise
    # bound), 0.96 / 0.96 with 8, 0.94 with 12; pitched cameras 0.98-0.99 -> 0.99-1.0.
    # The real frame keeps 94 % of its floor pixels (the rest mostly the wall's base).
    # 0 rows disables the check.
    vertical_rows: int = 8
    vertical_frac: float = 0.7
    vertical_noise_k: float = 4.0
    # The floor's own noise, measured on each frame (1.4826 x the median absolute residual
    # of the pixels that fed the final fit): the per-pixel band is at least this many times
    # it. The Kinect v1 model above is too narrow for other sensors: a real Kinect v2 frame
    # on a dark carpet (kv2_esanet_livingroom) shows a ~3 cm floor sigma at 1.9 m against the
    # model's 8 mm, and its floor pixels outside the band joined a table, a sofa and the walls
    # into one segment. 2.5 as noise_k; 0 turns it off. Measured on rendered rooms with
    # every sensor model (benchmarks/real_frames.py): see the README's real-frame table.
    measured_noise_k: float = 2.5
    seed: int = 0


@dataclass(frozen=True)
class DCGDParams(_CommonParams):
    """DCGD settings; dz, h_err and size_err are the values of the authors' code."""

    dz_m: float = 0.015  # depth step between cuts: 15 mm (authors' code)
    h_err_m: float = 0.020  # height jump that splits a cut: 20 mm (authors' code)
    size_err: int = 3  # sub-cuts shorter than this (columns) are noise (authors' code)
    # Columns with no pixel in a cut that may sit inside one sub-cut (decimated
    # columns): Kinect dropouts leave single empty columns on the floor.
    max_gap: int = 2
    # Sub-cuts of one cut at most this many (decimated) columns apart are neighbours for
    # the convex test (max_gap + 1: they touch but for a dropout). Measured here: 3, 12
    # and 30 columns give the same results on 60 random sim frames.
    meet_gap: int = 3
    # The cuts run on every row_step-th row of the decimated grid (all its columns).
    # Measured here on 60 random sim frames: 2 (every 4th image row) halves the time of
    # the cuts but takes a box top for the floor on 2 more frames, so 1.
    row_step: int = 1
    # Rounds of convex removal: stacked bumps (a box on a box) need one round per level.
    # Measured here: 1 and 4 rounds keep the same candidates on the sim rooms, 0 lets
    # 7 % more object pixels through; 4 covers stacks three deep.
    rounds: int = 4


@dataclass(frozen=True)
class RansacParams(_CommonParams):
    """RANSAC plane baseline: the best-supported plane whose normal points roughly up
    (same scoring and level search as DCGD's fit, on all points)."""

    ransac_iterations: int = 200  # more hypotheses than DCGD's fit: all points compete
    ransac_threshold_m: float = 0.02  # inlier distance (m), as in Open3D's segment_plane examples
    # Hypotheses are sampled from the bottom quarter of the image, where a level or
    # down-pitched camera sees the floor (real frame: floor in rows 400-480 of 480); a
    # uniform sample there is about half floor instead of ~7 % over the whole frame.
    sample_from_row: float = 0.75


@dataclass
class GroundResult:
    """Ground mask, hole mask and the floor plane; see docs/ARCHITECTURE.md."""

    mask: np.ndarray
    hole_mask: np.ndarray
    plane: np.ndarray | None
    pose: Pose | None
    estimated: bool
    found: bool
    method: str
    warnings: list[str] = field(default_factory=list)
    # Pixels with a reading inside the pass-through range (the occupied space is
    # in_range & ~mask & ~hole_mask).
    in_range: np.ndarray | None = None
    # Full-resolution height above the plane (m), NaN without a reading or plane.
    height_m: np.ndarray | None = None

    @property
    def n_ground(self) -> int:
        return int(np.count_nonzero(self.mask))

    def occupied(self) -> np.ndarray:
        """Pixels in range that are neither ground nor hole: the occupied space."""
        base = self.in_range if self.in_range is not None else np.ones_like(self.mask)
        return base & ~self.mask & ~self.hole_mask


def _check_points(points_cam: np.ndarray, camera: Camera) -> np.ndarray:
    if not isinstance(points_cam, np.ndarray) or points_cam.ndim != 3 or points_cam.shape[2] != 3:
        raise InputError(f"points must be an (H, W, 3) array, got shape {getattr(points_cam, 'shape', None)}")
    if points_cam.shape[:2] != (camera.height, camera.width):
        raise InputError(
            f"points are {points_cam.shape[1]} x {points_cam.shape[0]} but the camera is "
            f"{camera.width} x {camera.height}"
        )
    return points_cam.astype(np.float32, copy=False)


def _in_range(z: np.ndarray, p: _CommonParams) -> np.ndarray:
    """Readings inside the pass-through range (NaN is outside)."""
    with np.errstate(invalid="ignore"):
        return (z >= p.z_min_m) & (z <= p.z_max_m)


def _normalise_plane(n: np.ndarray, d: float) -> np.ndarray:
    """Unit normal pointing towards the camera side (d > 0 means the camera is above)."""
    norm = float(np.linalg.norm(n))
    n, d = n / norm, d / norm
    if d < 0:
        n, d = -n, -d
    return np.array([n[0], n[1], n[2], d], dtype=np.float64)


def _lsq_plane(pts: np.ndarray, max_points: int = 20000) -> np.ndarray:
    """Total least-squares plane through (N, 3) points: the eigenvector of the smallest
    eigenvalue of their 3 x 3 scatter matrix (an SVD of the N x 3 matrix took ~4 ms for
    6e4 points here). More than max_points are thinned by an even stride."""
    if len(pts) > max_points:
        pts = pts[:: -(-len(pts) // max_points)]
    pts = pts.astype(np.float64)
    c = pts.mean(axis=0)
    x = pts - c
    _, vec = np.linalg.eigh(x.T @ x)
    n = vec[:, 0]
    return _normalise_plane(n, -float(n @ c))


def _ransac_plane(
    pts: np.ndarray, p: _CommonParams, iterations: int, threshold: float, hyp_pts: np.ndarray | None = None,
    grid: tuple[np.ndarray, np.ndarray] | None = None, retry: bool = True,
) -> np.ndarray | None:
    """Plane with the best score among normals within max_tilt of the camera's up axis.

    Hypotheses are drawn from ``hyp_pts`` (default: ``pts``) and all are scored against
    one random subset of ``pts`` at once. The winner is refined by least squares on its
    inliers (two rounds). ``grid``: the decimated (points, valid) image; given, no level
    and no returned plane is a raised top (:func:`_raised_top`): the search is repeated
    once among the points below the top (``retry``), else None.
    """
    n_pts = len(pts)
    if n_pts < 3:
        return None
    rng = np.random.default_rng(p.seed)
    if n_pts > p.ransac_max_points:
        pts = pts[rng.integers(0, n_pts, p.ransac_max_points)]  # (a permutation costs ~1 ms)
        n_pts = len(pts)
    pts = pts.astype(np.float64)
    hyp = pts if hyp_pts is None or len(hyp_pts) < 3 else hyp_pts.astype(np.float64)
    idx = rng.integers(0, len(hyp), size=(iterations, 3))
    a, b, c = hyp[idx[:, 0]], hyp[idx[:, 1]], hyp[idx[:, 2]]
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1)
    good = norms > 1e-9
    if not good.any():
        return None
    normals = normals[good] / norms[good, None]
    a = a[good]
    # orient each normal towards camera "up" (-y) and reject steep ones (walls)
    flip = normals[:, 1] > 0
    normals[flip] *= -1
    cos_tilt = -normals[:, 1]
    ok = cos_tilt >= math.cos(math.radians(p.max_tilt_deg))
    if not ok.any():
        return None
    normals, a = normals[ok], a[ok]
    ds = -np.einsum("ij,ij->i", normals, a)
    scores = _scores(pts, normals, ds, threshold, p)
    best = int(np.argmax(scores))
    if scores[best] < 3:
        return None
    plane = _normalise_plane(normals[best], float(ds[best]))
    level = _best_level(pts, normals[best], p, threshold, grid)
    if level is not None:
        plane = _normalise_plane(normals[best], level)
    for _ in range(2):
        inl = np.abs(pts @ plane[:3] + plane[3]) < threshold
        if inl.sum() < 3:
            break
        plane = _lsq_plane(pts[inl])
    if level is None and grid is not None and _raised_top(grid, plane, p, threshold):
        # the winner lies on a raised top and no level below it along its normal holds
        # (a top a few degrees off the floor spreads the floor over levels): the floor is
        # below it, searched for once more among the points below the top
        if not retry:
            return None
        top = _normalise_plane(normals[best], float(ds[best]))
        under = pts[(pts @ top[:3] + top[3]) < -p.below_m]
        return _ransac_plane(under, p, iterations, threshold, None, grid, retry=False)
    return plane


def _scores(pts: np.ndarray, normals: np.ndarray, ds: np.ndarray, threshold: float, p: _CommonParams) -> np.ndarray:
    """Each hypothesis plane's (normals[i], ds[i]) score on the (N, 3) float64 points: its
    inliers within ``threshold``, less ``below_weight`` per point more than ``below_m``
    under it. The floor is the lowest large plane: points far below a hypothesis (a wall or
    a table top taken for the floor) count against it.

    The signed distances are a (hypotheses, points) matrix, each hypothesis a contiguous
    row counted along it: 0.29 against 0.38 ms for the (points, hypotheses) matrix counted
    down its columns (64 hypotheses, 2,000 points of the real Kinect frame, measured here,
    one thread); the same GEMM products, so the same scores (tests/test_ground.py)."""
    signed = normals @ np.ascontiguousarray(pts.T)
    signed += ds[:, None]
    inliers = np.count_nonzero(np.abs(signed) < threshold, axis=1)
    return inliers - p.below_weight * np.count_nonzero(signed < -p.below_m, axis=1)


def _best_level(pts: np.ndarray, n: np.ndarray, p: _CommonParams, threshold: float,
                grid: tuple[np.ndarray, np.ndarray] | None = None) -> float | None:
    """Among the planes parallel to the winner, the best one at a plausible camera height.

    Every horizontal surface (floor, table tops, a bathtub's bottom, a pit's bottom)
    shares the floor's normal, so the winning hypothesis has the right orientation even
    when it lies on the wrong surface. Each point implies a camera height (its distance
    below the camera along the normal); levels are scored like the hypotheses (support
    minus below_weight per point under them), but only at heights a worn camera can
    have (min_height_m-max_height_m). Measured here: a bathtub filling the lower image
    of a level camera at 0.9 m (sim "furniture" seed 3) won RANSAC with its bottom at
    an implied 0.33 m, the floor is the best level at a plausible height.

    ``grid`` (the decimated (points, valid) image) given, a level that is a raised top
    (:func:`_raised_top`: a bed or a bathtub filling the lower image, lower ground past it
    on opposite sides) gives way to the best level below it, up to ``raised_tries``
    levels; None when they all are.
    """
    t = np.sort(-(pts @ n))  # implied camera heights, n pointing up (n_y < 0)
    levels = np.arange(p.min_height_m, p.max_height_m + 1e-9, 0.01)
    support = np.searchsorted(t, levels + threshold) - np.searchsorted(t, levels - threshold)
    below = t.size - np.searchsorted(t, levels + p.below_m)
    score = support - p.below_weight * below
    off = int(round(p.peak_offset_m / 0.01))
    best = int(np.argmax(score))
    if grid is not None:
        for _ in range(max(1, p.raised_tries)):
            if support[best] < max(3, 0.01 * t.size):
                return None
            if not _raised_top(grid, _normalise_plane(n, float(levels[best])), p, threshold):
                break
            score[: best + off + 1] = -np.inf  # the floor lies below a raised top (and its thickness)
            best = int(np.argmax(score))
        else:
            return None
    if support[best] < max(3, 0.01 * t.size):
        return None
    # a floor is a peak: a wall crossed by every level (known tilt, no floor) is not
    side = [support[i] for i in (best - off, best + off) if 0 <= i < support.size]
    if side and support[best] < p.peak_ratio * max(side):
        return None
    return float(levels[best])


def _raised_top(grid: tuple[np.ndarray, np.ndarray], plane: np.ndarray, p: _CommonParams, threshold: float) -> bool:
    """Whether the level ``plane`` is lined by lower ground on two opposite sides: a raised top.

    The floor can be seen below itself only through an opening or past a drop, so lower
    ground lines it on one side (the far side past a stairwell's edge, the near side where
    a pit's rim is out of view) or on two adjacent ones (a pit or a stairwell in a corner of
    the view), not on both sides of it. A bed or a bathtub filling the lower image is a
    large level at a plausible camera height too, but the ground runs on past it: lower
    under its near edge (its front face and the floor before it) and past its far edge, or
    on its left and on its right. On every image column (far and near sides) and row (left
    and right) the pixels lower than ``below_m`` past the level's outermost pixel on that
    line are counted; a side is lined when the lines with ``raised_min_px`` of them hold
    ``raised_side_share`` of the level's pixels. ``grid``: the decimated (points, valid).
    """
    pts, valid = grid
    h = _plane_heights(pts, plane)
    with np.errstate(invalid="ignore"):
        on = valid & (np.abs(h) < threshold)
        low = valid & (h < -p.below_m)
    n_on = int(np.count_nonzero(on))
    if n_on == 0 or np.count_nonzero(low) < 2 * p.raised_min_px:  # (a floor seldom has any)
        return False
    for axis in (0, 1):  # along columns: far (top rows) and near sides; along rows: left, right
        size = on.shape[axis]
        idx = np.arange(size).reshape((-1, 1) if axis == 0 else (1, -1))
        first = on.argmax(axis=axis)  # the level's outermost pixel on each line
        last = size - 1 - np.flip(on, axis=axis).argmax(axis=axis)
        first, last = np.expand_dims(first, axis), np.expand_dims(last, axis)
        per_line = np.count_nonzero(on, axis=axis)
        lined = 0
        for past in (idx < first, idx > last):
            line_ok = np.count_nonzero(low & past, axis=axis) >= p.raised_min_px
            lined += int(per_line[line_ok].sum()) >= p.raised_side_share * n_on
        if lined == 2:  # both opposite sides: the ground runs on past the level
            return True
    return False


def dcgd_candidates(points: np.ndarray, valid: np.ndarray, p: DCGDParams) -> np.ndarray:
    """DCGD on an organised grid: a bool mask of the ground candidates (steps 1-4).

    ``points`` (h, w, 3) camera frame, ``valid`` (h, w) readings inside the range.
    """
    out = np.zeros(valid.shape, dtype=bool)
    out.ravel()[_dcgd_index(np.ascontiguousarray(points, dtype=np.float32), valid, p)] = True
    return out


def _lowest_in_cuts(planes: tuple[np.ndarray, np.ndarray], valid: np.ndarray, p: DCGDParams
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """DCGD step 2: in each (depth cut, image column) cell the lowest valid pixel (the
    largest camera y). Returns the winners' flat indices (row-major), their cell keys and
    each cell's largest y (-inf where empty), over the whole grid's planes: the invalid
    pixels are keyed to a cell of their own that no pixel wins, rather than gathered out
    (test_ground compares it with the gather)."""
    h, w = valid.shape
    n_cuts = int(math.floor((p.z_max_m - p.z_min_m) / p.dz_m)) + 1
    y, z = (np.ascontiguousarray(a).ravel() for a in planes)
    with np.errstate(invalid="ignore"):  # NaN where there is no reading: never valid
        cut = ((z - p.z_min_m) / p.dz_m).astype(np.int64)
        np.clip(cut, 0, n_cuts - 1, out=cut)
        key = (cut.reshape(h, w) * w + np.arange(w)).ravel()
        key[~valid.ravel()] = n_cuts * w  # the invalid pixels' own cell
        best = np.full(n_cuts * w + 1, -np.inf, dtype=np.float32)
        np.maximum.at(best, key, y)
        best[-1] = np.inf  # no pixel wins the invalid pixels' cell
        flat = np.flatnonzero(y >= best[key])
    return flat, key[flat], best[:-1]


def _dcgd_index(points: np.ndarray, valid: np.ndarray, p: DCGDParams,
                planes: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Flat indices (into an (h, w) grid, contiguous points) of the DCGD candidates.

    ``planes``: the points' y and z as contiguous (h, w) planes, when the caller has them
    (detect_ground from the depth image; otherwise they are copied out of ``points``).
    Step 2 runs over the whole grid, the invalid pixels keyed to a cell of their own,
    rather than on a gather of the valid ones: the same winners in the same order (the
    gather is kept in test_ground as the reference), 0.63 against 0.94 ms for that part on
    the real Kinect frame's grid (79 % of it valid; measured here, one thread)."""
    h, w = valid.shape
    if planes is None:
        planes = (points[..., 1], points[..., 2])
    flat, keys_w, best = _lowest_in_cuts(planes, valid, p)
    if flat.size == 0:
        return flat
    # one value per occupied (cut, column), in row-major (cut, column) order
    cell = np.flatnonzero(np.isfinite(best))
    if cell.size == 0:
        return flat[:0]
    cy = best[cell].astype(np.float64)
    ccut = cell // w
    ccol = cell - ccut * w  # cell % w (see cols)
    # step 3: split into sub-cuts at jumps > h_err, gaps > max_gap or a new cut
    brk = np.ones(cell.size, dtype=bool)
    brk[1:] = (
        (ccut[1:] != ccut[:-1])
        | (ccol[1:] - ccol[:-1] > p.max_gap + 1)
        | (np.abs(cy[1:] - cy[:-1]) > p.h_err_m)
    )
    sub = np.cumsum(brk) - 1
    n_sub = int(sub[-1]) + 1
    size = np.bincount(sub, minlength=n_sub)
    starts = np.flatnonzero(brk)
    ends = np.append(starts[1:], cell.size) - 1
    s_cut, s_first, s_last = ccut[starts], ccol[starts], ccol[ends]
    y_first, y_last = cy[starts], cy[ends]
    alive = size >= p.size_err
    # step 4: remove convex sub-cuts (higher than every adjacent sub-cut), repeatedly
    adj_gap = p.meet_gap  # sub-cuts this close (columns) meet
    for _ in range(p.rounds):
        ids = np.flatnonzero(alive)
        if ids.size < 2:
            break
        same_prev = np.zeros(ids.size, dtype=bool)
        same_prev[1:] = (s_cut[ids[1:]] == s_cut[ids[:-1]]) & (
            s_first[ids[1:]] - s_last[ids[:-1]] <= adj_gap
        )
        # left junction of ids[i] is with ids[i-1]; right junction of ids[i] with ids[i+1]
        has_left = same_prev
        has_right = np.append(same_prev[1:], False)
        # "higher" = smaller camera y by more than h_err at the facing ends
        higher_left = np.zeros(ids.size, dtype=bool)
        higher_left[1:] = y_first[ids[1:]] < y_last[ids[:-1]] - p.h_err_m
        higher_right = np.zeros(ids.size, dtype=bool)
        higher_right[:-1] = y_last[ids[:-1]] < y_first[ids[1:]] - p.h_err_m
        convex = (has_left | has_right) & (~has_left | higher_left) & (~has_right | higher_right)
        if not convex.any():
            break
        alive[ids[convex]] = False
    keep_cell = np.zeros(best.size, dtype=bool)  # one per (cut, column) cell
    keep_cell[cell[alive[sub]]] = True
    return flat[keep_cell[keys_w]]


def _plane_heights(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """n . p + d of every point of an (h, w, 3) cloud, (h, w) float32, NaN kept.

    One cv2.transform pass (a 1 x 4 matrix): 0.13 against 0.30 ms for numpy's product and
    shift on a VGA cloud, 0.04 against 0.09 ms on its decimated grid (measured here, one
    thread); float32 either way, rounded differently in the last bit where the two fuse
    multiply-adds differently (up to 2.4e-7 m on the real Kinect frame's grid)."""
    m = np.asarray(plane, dtype=np.float32).reshape(1, 4)
    return cv2.transform(np.ascontiguousarray(points, dtype=np.float32), m).reshape(points.shape[:2])


def _decide(points: np.ndarray, z: np.ndarray, in_range: np.ndarray | None, plane: np.ndarray, p: _CommonParams,
            floor_sigma_m: float = 0.0):
    """Full-resolution height above the plane, ground mask and hole mask (``z``: the
    points' depth channel, see detect_ground).

    The axial noise sigma(z) = c z^2 moves a point along its ray; its height changes by
    sigma(z) |n . r| with r = p / z, and |n . r| = (d - height) / z ~ d / z near the
    plane. So the height noise of a floor pixel is c z d (small at grazing angles) and
    the band is |h| < tol + s z with s = noise_k c d. (cv2.transform + cv2.inRange for the
    whole decision took 3-4 ms here, these numpy passes ~1.3 ms; only the height is cv2's.)

    ``floor_sigma_m``: the height noise measured on this frame's floor (see
    measured_noise_k); the band is at least measured_noise_k times it, so a sensor noisier
    than the Kinect v1 model (time of flight on a dark carpet, stereo at range) does not
    leave its floor as a carpet of small "objects" that link everything standing on it.
    """
    height = _plane_heights(points, plane)
    return _masks(height, z, in_range, plane, p, floor_sigma_m)


def _masks(height: np.ndarray, z: np.ndarray, in_range: np.ndarray | None, plane: np.ndarray, p: _CommonParams,
           floor_sigma_m: float = 0.0):
    """:func:`_decide`'s per-pixel decision from the height above the plane and the depth z."""
    s = np.float32(p.noise_k * p.sigma_coeff * abs(float(plane[3])))
    band = z * s  # NaN where no reading: every comparison below is False
    floor_band = np.float32(p.measured_noise_k * floor_sigma_m)
    with np.errstate(invalid="ignore"):
        if floor_band > 0:
            np.maximum(band, floor_band - np.float32(p.tol_m), out=band)
        hole = (height + band) < np.float32(-p.hole_m)
        band += np.float32(p.tol_m)
        ground = np.abs(height) < band
    if in_range is None:
        in_range = _in_range(z, p)
    ground &= in_range
    hole &= in_range
    return height, ground, hole


def _drop_vertical(ground: np.ndarray, height: np.ndarray, z: np.ndarray, d: float, fy: float,
                   p: _CommonParams) -> None:
    """Un-mark ground pixels on a rising surface: the bottom centimetres of an object.

    On the floor the pixel k rows up lies at the same height; on an object's face it is
    about k z / fy higher. A pixel whose k-th neighbour up is higher by more than
    z * max(vertical_frac k / fy, vertical_noise_k sqrt(2) c d) (most of the rise of a
    vertical face, or well above the height noise of two floor pixels) and that itself
    lies half a rise step above the plane is not floor; the second test keeps the floor
    pixels right under an object's edge.
    """
    k = int(p.vertical_rows)
    if k <= 0 or ground.shape[0] <= k:
        return
    t0 = np.float32(max(p.vertical_frac * k / fy, p.vertical_noise_k * math.sqrt(2.0) * p.sigma_coeff * abs(d)))
    t1 = np.float32(p.vertical_frac * k / fy / 2)
    w = ground.shape[1]
    flat = np.flatnonzero(ground[k:])  # candidates only: usually a small part of the frame
    if flat.size < ground.size // 4:
        flat += k * w
        hf = height.ravel()
        lower, upper = np.take(hf, flat), np.take(hf, flat - k * w)
        # the depth image (Pipeline.run) is gathered flat: 0.02 against 0.10 ms for the 2-D
        # gather on the real Kinect frame (measured here, one thread); a strided view (a
        # points array's z channel) is gathered 2-D, with no copy of it
        if z.flags.c_contiguous:
            zf = np.take(z.ravel(), flat)
        else:
            row = flat // w
            zf = z[row, flat - row * w]
        with np.errstate(invalid="ignore"):
            rise = ((upper - lower) > zf * t0) & (lower > zf * t1)
        ground.ravel()[flat[rise]] = False
        return
    with np.errstate(invalid="ignore"):
        zk = z[k:]
        lower = height[k:]
        # rising, and itself above the floor (not the floor pixel right under an object)
        rise = ((height[:-k] - lower) > zk * t0) & (lower > zk * t1)
    ground[k:] &= ~rise


def _check_plane(plane: np.ndarray, p: _CommonParams) -> tuple[Pose, list[str]]:
    pose = Pose.from_floor_plane(plane)
    problems = []
    if plane[1] > 0:
        problems.append("the plane's up side faces away from the image's up (camera upside down or a ceiling)")
    if not (p.min_height_m <= pose.height_m <= p.max_height_m):
        problems.append(f"camera height {pose.height_m:.2f} m outside {p.min_height_m}-{p.max_height_m} m")
    if not (p.min_pitch_deg <= pose.pitch_deg <= p.max_pitch_deg):
        problems.append(f"pitch {pose.pitch_deg:.1f} deg outside {p.min_pitch_deg}-{p.max_pitch_deg} deg")
    if abs(pose.roll_deg) > p.max_roll_deg:
        problems.append(f"roll {pose.roll_deg:.1f} deg beyond +-{p.max_roll_deg} deg")
    return pose, problems


def _refine(sub_pts: np.ndarray, sub_valid: np.ndarray, plane: np.ndarray, pose: Pose, params: _CommonParams
            ) -> tuple[np.ndarray, Pose, float, int]:
    """Least-squares refit of ``plane`` on the decimated pixels within ``fit_band_m`` of it:
    (plane, pose, the floor's height noise, the pixels it rests on). The refit is kept only
    when it passes :func:`_check_plane`."""
    h_sub = _plane_heights(sub_pts, plane).ravel()
    with np.errstate(invalid="ignore"):
        g_sub = sub_valid.ravel() & (np.abs(h_sub) < params.fit_band_m)
    g_idx = np.flatnonzero(g_sub)
    if g_idx.size < 3:
        return plane, pose, 0.0, int(g_idx.size)
    support = int(g_idx.size)
    g_idx = g_idx[:: -(-g_idx.size // 20000)]  # 2e4 evenly spread pixels fix a plane
    fit_pts = np.take(sub_pts.reshape(-1, 3), g_idx, axis=0)
    refined = _lsq_plane(fit_pts)
    r_pose, r_problems = _check_plane(refined, params)
    if not r_problems:
        plane, pose = refined, r_pose
    res = fit_pts.astype(np.float64) @ plane[:3] + plane[3]
    # the median absolute deviation; perception.quantile's median is np.median's, without its
    # set-up (~0.1 ms of the two calls here); res is finite (NaN and inf fail the band above)
    floor_sigma = 1.4826 * float(median(np.abs(res - median(res))))
    return plane, pose, floor_sigma, support


def detect_ground(
    points_cam: np.ndarray,
    camera: Camera,
    method: str = "dcgd",
    pose: Pose | None = None,
    params: DCGDParams | RansacParams | None = None,
    depth: np.ndarray | None = None,
) -> GroundResult:
    """Find the floor in an organised camera-frame cloud (NaN = no reading).

    ``depth``: the depth image the cloud was back-projected from (``points_cam`` is
    ``camera.backproject(depth)``), when the caller has it, as Pipeline.run does. The same
    results, sooner: the range test, the noise band and the rise test pass over it instead of
    the cloud's strided z channel (a pass took ~8 x longer there: 640 x 480, a multiply 0.82
    against 0.09 ms here), and the decimated grid is back-projected from it (:func:`_sub_points`)
    instead of gathered from the cloud (1.2 ms here).

    ``pose``: a known pose is used as it is (``estimated`` False), even where little
    floor is in view; one whose height is NaN (an IMU gives pitch and roll only) gets
    its height estimated, one whose pitch and roll are NaN (only the height is known)
    gets them estimated (``estimated`` True in both). "No ground" is an outcome, not an error: ``found`` is False, the masks are
    empty and ``warnings`` says why.
    """
    if method not in ("dcgd", "ransac"):
        raise InputError(f"unknown ground method {method!r} (known: dcgd, ransac)")
    if params is None:
        params = DCGDParams() if method == "dcgd" else RansacParams()
    pts = _check_points(points_cam, camera)
    hgt, wid = pts.shape[:2]
    z = pts[..., 2] if depth is None else np.asarray(depth, dtype=np.float32)
    if z.shape != (hgt, wid):
        raise InputError(f"depth is {z.shape[1]} x {z.shape[0]} but the points are {wid} x {hgt}")
    in_range = _in_range(z, params)
    empty = np.zeros((hgt, wid), dtype=bool)
    warnings: list[str] = []

    def none_found(reason: str) -> GroundResult:
        # a rejected estimate is named in the warning, not returned: downstream stages
        # must not place objects with an implausible pose
        warnings.append(f"no ground found: {reason}")
        return GroundResult(
            mask=empty, hole_mask=empty.copy(), plane=None, pose=None, estimated=True, found=False,
            method=method, warnings=warnings, in_range=in_range, height_m=None,
        )

    if pose is not None and not math.isfinite(pose.height_m):
        # pitch and roll known (an IMU), height not: the floor is the best parallel
        # level at a plausible height (see _best_level), on the decimated grid
        s = max(1, int(params.step))
        known = Pose(1.0, pose.pitch_deg, pose.roll_deg).floor_plane_cam()
        sub = pts[::s, ::s][in_range[::s, ::s]]
        if len(sub) > params.ransac_max_points:
            sub = sub[np.random.default_rng(params.seed).choice(len(sub), params.ransac_max_points, replace=False)]
        level = _best_level(sub.astype(np.float64), known[:3], params, params.ransac_threshold_m,
                            grid=(np.ascontiguousarray(pts[::s, ::s]), in_range[::s, ::s]))
        if level is None:
            warnings.append("no ground found: no floor level at the given pitch and roll")
            return GroundResult(empty, empty.copy(), None, None, True, False, method, warnings, in_range, None)
        pose = Pose(level, pose.pitch_deg, pose.roll_deg)
        plane = np.asarray(pose.floor_plane_cam(), dtype=np.float64)
        height, ground, hole = _decide(pts, z, in_range, plane, params)
        _drop_vertical(ground, height, z, float(plane[3]), camera.fy, params)
        found = int(np.count_nonzero(ground)) >= params.min_ground_pixels
        if not found:
            warnings.append("no ground found: too few pixels on the floor level at the given pitch and roll")
            ground, hole = empty, empty.copy()
        return GroundResult(ground, hole, plane, pose, True, found, method, warnings, in_range, height)
    if pose is not None and not (math.isfinite(pose.pitch_deg) and math.isfinite(pose.roll_deg)):
        # height known, tilt not: the floor's orientation from the frame (as with no
        # pose), its level from the given height
        if math.isnan(pose.pitch_deg) != math.isnan(pose.roll_deg):
            raise InputError("a pose with a known height needs both pitch and roll, or neither")
        est = detect_ground(points_cam, camera, method, None, params, depth)
        if est.pose is None:
            est.warnings.append("the camera's pitch and roll could not be estimated from the floor")
            return est
        pose = Pose(pose.height_m, est.pose.pitch_deg, est.pose.roll_deg)
        plane = np.asarray(pose.floor_plane_cam(), dtype=np.float64)
        height, ground, hole = _decide(pts, z, in_range, plane, params)
        _drop_vertical(ground, height, z, float(plane[3]), camera.fy, params)
        n = int(np.count_nonzero(ground))
        if n < params.min_ground_pixels:  # the given height disagrees with the floor seen
            est.warnings.append(f"only {n} pixels lie on the floor at the given height "
                                f"({est.pose.height_m:.2f} m estimated): is the height right?")
        return GroundResult(ground, hole, plane, pose, True, n >= params.min_ground_pixels, method, est.warnings,
                            in_range, height)
    if pose is not None:
        # A given pose is trusted: the floor is wherever it puts it, however little of it
        # the camera sees. Emptying the masks here would keep the pose but turn the floor
        # pixels into obstacles and drop the holes.
        plane = np.asarray(pose.floor_plane_cam(), dtype=np.float64)
        height, ground, hole = _decide(pts, z, in_range, plane, params)
        _drop_vertical(ground, height, z, float(plane[3]), camera.fy, params)
        n = int(np.count_nonzero(ground))
        if n < params.min_ground_pixels:
            warnings.append(
                f"only {n} pixels lie on the floor of the given pose (fewer than {params.min_ground_pixels}): "
                "is the pose right?"
            )
        found = n >= params.min_ground_pixels  # "found" says the frame confirms the floor; the masks stay
        return GroundResult(ground, hole, plane, pose, False, found, method, warnings, in_range, height)

    if not in_range.any():
        return none_found(f"no depth reading within {params.z_min_m}-{params.z_max_m} m")
    s = max(1, int(params.step))
    planes = None
    if depth is None:
        sub_pts = np.ascontiguousarray(pts[::s, ::s])  # gathers from a strided view are slow
    else:
        sub_pts, *planes = _sub_cloud(z, camera, s)
    sub_valid = in_range[::s, ::s]
    if method == "dcgd":
        r = max(1, int(params.row_step))
        grid = np.ascontiguousarray(sub_pts[::r]) if r > 1 else sub_pts
        if planes is not None and r > 1:
            planes = [a[::r] for a in planes]
        idx = _dcgd_index(grid, sub_valid[::r], params, planes=planes)
        cand_pts = np.take(grid.reshape(-1, 3), idx, axis=0)
        if len(cand_pts) < 3:
            return none_found("DCGD kept no floor candidates")
        plane = _ransac_plane(cand_pts, params, params.ransac_iterations, params.ransac_threshold_m,
                              grid=(sub_pts, sub_valid))
    else:
        # hypotheses from the lower part of the image, where a forward-looking camera
        # sees the floor; all points score them
        low = sub_valid.copy()
        low[: int(low.shape[0] * params.sample_from_row), :] = False
        plane = _ransac_plane(sub_pts[sub_valid], params, params.ransac_iterations, params.ransac_threshold_m,
                              hyp_pts=sub_pts[low], grid=(sub_pts, sub_valid))
    if plane is None:
        return none_found("no plane with an upward normal")
    est_pose, problems = _check_plane(plane, params)
    if problems:
        return none_found("; ".join(problems))
    # least-squares fit on the decimated pixels within fit_band_m of the plane (wider
    # than the per-pixel decision: a short stretch of floor constrains pitch poorly, so
    # every floor pixel helps), then the per-pixel decision at full resolution
    plane, est_pose, floor_sigma, _ = _refine(sub_pts, sub_valid, plane, est_pose, params)
    height, ground, hole = _decide(pts, z, in_range, plane, params, floor_sigma)
    _drop_vertical(ground, height, z, float(plane[3]), camera.fy, params)
    # count_nonzero, not sum: a VGA mask in 0.015 against 0.11 ms here (sum widens every bool)
    n = int(np.count_nonzero(ground))
    if n < params.min_ground_pixels:
        return none_found(f"only {n} pixels on the best floor plane (need {params.min_ground_pixels})")
    return GroundResult(ground, hole, plane, est_pose, True, True, method, warnings, in_range, height)


# A frame's floor is taken from the previous frame's plane only when the refit stays this close
# to it: the rendered walks' head bob and pitch sway (semsynth.sim.walk) move the plane by at
# most ~1.5 degrees and ~2 cm between frames at 15 frames/s (2 degrees of sway at 1.8 Hz,
# 2.5 cm of bob); the bounds are about 4 x that, chosen, not tuned. A larger change is a wrong
# lock (a low table top, a landing) or a jolt, and the frame goes to the full detection instead.
TRACK_MAX_TURN_DEG = 6.0
TRACK_MAX_SHIFT_M = 0.08
# The floor is searched for among the pixels within this of the previous frame's plane (m):
# the rendered walks' pitch sway (2 deg at 1.8 Hz: <= 1.5 deg a frame at 15 frames/s) moves
# the floor 4 m ahead by up to 10 cm, the bob (2.5 cm) by up to 2 cm (semsynth.sim.walk).
TRACK_BAND_M = 0.15


def _rays(camera: Camera, step: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(1, W) and (H, 1) float32 ray slopes (u - cx) / fx and (v - cy) / fy of every
    ``step``-th column and row."""
    u = (np.arange(0, camera.width, step, dtype=np.float32) - np.float32(camera.cx)) / np.float32(camera.fx)
    v = (np.arange(0, camera.height, step, dtype=np.float32) - np.float32(camera.cy)) / np.float32(camera.fy)
    return u[None, :], v[:, None]


def _sub_points(depth: np.ndarray, camera: Camera, step: int) -> np.ndarray:
    """``camera.backproject(depth)[::step, ::step]``, the same numbers (the same float32
    ray slopes times the same depths), from the decimated depth alone."""
    return _sub_cloud(depth, camera, step)[0]


def _sub_cloud(depth: np.ndarray, camera: Camera, step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_sub_points` and its y and z as contiguous planes (for :func:`_dcgd_index`);
    the planes interleaved by one cv2.merge (as Camera.backproject)."""
    sub_d = np.ascontiguousarray(depth[::step, ::step], dtype=np.float32)
    su, sv = _rays(camera, step)
    sub_y = sub_d * sv
    return cv2.merge([sub_d * su, sub_y, sub_d]), sub_y, sub_d


def track_ground(depth: np.ndarray, camera: Camera, prior_plane: np.ndarray,
                 params: DCGDParams | RansacParams | None = None) -> GroundResult | None:
    """The floor of a frame in a stream, from the previous frame's plane: None where the
    frame must go to :func:`detect_ground` instead.

    A walking camera's floor moves little between frames, so DCGD's cuts (the candidates of
    the full detection, ~2.5 ms a VGA frame) are replaced by the pixels within
    ``TRACK_BAND_M`` of the previous plane, which go to the same RANSAC and least-squares
    refit; the per-pixel decision is the full detection's (:func:`_masks`,
    :func:`_drop_vertical`), taken straight from the depth image: the height above the
    plane is depth x (n . r) + d with r the pixel's ray, so the frame is never
    back-projected at full resolution. The result is refused (None) when the fit fails
    :func:`_check_plane`, leaves the previous plane by more than ``TRACK_MAX_TURN_DEG`` /
    ``TRACK_MAX_SHIFT_M``, or finds too few floor pixels; the caller then runs the full
    detection (and should anyway, now and then, so that a wrong lock cannot last:
    :class:`semsynth.stream.run.StreamProcessor` does every ``full_ground_every`` frames).

    ``depth``: (H, W) float32 metres, NaN for no reading, on ``camera``'s grid.
    """
    if params is None:
        params = DCGDParams()
    depth = np.asarray(depth, dtype=np.float32)
    if depth.shape != (camera.height, camera.width):
        raise InputError(f"depth is {depth.shape[1]} x {depth.shape[0]} but the camera is "
                         f"{camera.width} x {camera.height}")
    prior = np.asarray(prior_plane, dtype=np.float64)
    in_range = _in_range(depth, params)
    s = max(1, int(params.step))
    sub_pts = _sub_points(depth, camera, s)
    sub_valid = in_range[::s, ::s]
    if _check_plane(prior, params)[1]:
        return None
    h = sub_pts.reshape(-1, 3) @ prior[:3].astype(np.float32) + np.float32(prior[3])
    with np.errstate(invalid="ignore"):
        near = sub_valid.ravel() & (np.abs(h) < np.float32(TRACK_BAND_M))
    cand = np.take(sub_pts.reshape(-1, 3), np.flatnonzero(near), axis=0)
    if len(cand) * s * s < params.min_ground_pixels:
        return None
    plane = _ransac_plane(cand, params, params.ransac_iterations, params.ransac_threshold_m,
                          grid=(sub_pts, sub_valid))
    if plane is None:
        return None
    pose, problems = _check_plane(plane, params)
    if problems:
        return None
    plane, pose, floor_sigma, support = _refine(sub_pts, sub_valid, plane, pose, params)
    if support * s * s < params.min_ground_pixels:
        return None
    turn = math.degrees(math.acos(min(1.0, abs(float(plane[:3] @ prior[:3])))))
    if turn > TRACK_MAX_TURN_DEG or abs(float(plane[3] - prior[3])) > TRACK_MAX_SHIFT_M:
        return None
    u, v = _rays(camera)
    n = plane[:3].astype(np.float32)
    # n . r per pixel: a column term plus a row term (r = (u, v, 1))
    height = depth * (n[0] * u + (n[1] * v + n[2]))
    height += np.float32(plane[3])
    height, ground, hole = _masks(height, depth, in_range, plane, params, floor_sigma)
    _drop_vertical(ground, height, depth, float(plane[3]), camera.fy, params)
    n_ground = int(np.count_nonzero(ground))
    if n_ground < params.min_ground_pixels:
        return None
    method = "dcgd" if isinstance(params, DCGDParams) else "ransac"
    return GroundResult(ground, hole, plane, pose, True, True, f"{method}+tracked", [], in_range, height)

"""Temporal fusion: the camera's world pose, segments tracked as objects, labels decided over time.

Why: run frame by frame a chair is "sit" in one frame and unlabelled in the next and its
footprint jumps by a pin or two; a user cannot tell that flicker from a real change. Here

* :class:`PoseTracker` keeps the camera's height, pitch and roll from each frame's ground
  plane, smoothed, and holds the last good one (with a warning) when a frame has no ground or
  an implausible jump; the heading and the walk on the floor, which the ground cannot give,
  come from registering the top view of the occupied space to the previous frame's
  (:func:`register_2d`, a point-to-point ICP);
* :class:`Tracker` associates each frame's segments with world-frame tracks (Hungarian on
  centroid distance, or footprint containment when pieces merge), keeps a track through
  short occlusions and remembers it for longer (an object seen again gets its track and
  its votes back), moves its footprint only when
  the move is more than the noise, and decides its label by evidence with hysteresis
  (:class:`LabelEvidence`).

World frame: the first frame's ground frame (x right, y up, z forward), the camera's yaw
positive to the right, as in :mod:`semsynth.sim.walk`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from semsynth.perception.camera import Pose

# --------------------------------------------------------------------------- pose


@dataclass(frozen=True)
class PoseParams:
    """Smoothing and plausibility of the ground pose (each default with its reason)."""

    # exponential smoothing weight of a new frame: 0.5 halves plane noise while a real 2.5 cm
    # gait bob at 1.8 Hz, sampled at 15 Hz, is followed with a lag of one frame
    alpha: float = 0.5
    # a frame whose plane jumps more than this from the smoothed pose is not trusted (a
    # table top or a wall taken for the floor); gait moves the camera ~2.5 cm and 2-3 deg
    max_jump_m: float = 0.15
    max_jump_deg: float = 10.0


@dataclass
class WorldPose:
    """The camera's pose: on the floor (x, z, yaw in the world) and over it (height, pitch, roll)."""

    x_m: float
    z_m: float
    yaw_rad: float
    pose: Pose
    ground: bool  # this frame's own ground plane was used
    registered: bool  # the heading came from registration (else: predicted)

    def to_world_xz(self, xz: np.ndarray) -> np.ndarray:
        """(N, 2) camera ground-frame [x, z] -> world [x, z]."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        xz = np.asarray(xz, dtype=np.float64).reshape(-1, 2)
        return np.stack([c * xz[:, 0] + s * xz[:, 1] + self.x_m, -s * xz[:, 0] + c * xz[:, 1] + self.z_m], axis=1)

    def to_ground_xz(self, xz_w: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_world_xz`."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        d = np.asarray(xz_w, dtype=np.float64).reshape(-1, 2) - [self.x_m, self.z_m]
        return np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], axis=1)

    def to_dict(self) -> dict:
        return {"x_m": round(self.x_m, 4), "z_m": round(self.z_m, 4),
                "yaw_deg": round(math.degrees(self.yaw_rad), 3), "height_m": round(self.pose.height_m, 4),
                "pitch_deg": round(self.pose.pitch_deg, 3), "roll_deg": round(self.pose.roll_deg, 3),
                "ground": self.ground, "registered": self.registered}


def _rigid_2d(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rotation R (2x2) and shift t with dst ~ R src + t (Kabsch in 2-D)."""
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    h = (src - ms).T @ (dst - md)
    u, _, vt = np.linalg.svd(h)
    r = vt.T @ u.T
    if np.linalg.det(r) < 0:
        vt[-1] *= -1
        r = vt.T @ u.T
    return r, md - r @ ms


@dataclass(frozen=True)
class RegistrationParams:
    cell_m: float = 0.05  # the smallest match radius (metres)
    iterations: int = 8
    # matches farther than this are outliers; 0.3 m covers one frame's motion at 15 Hz
    # (1.4 m/s walking = 9 cm, a 60 deg/s turn moves a point 3 m away by 21 cm)
    max_match_m: float = 0.3
    min_points: int = 40  # fewer matched cells than this: too little structure, use the prediction
    # headings tried around the prediction (a 60 deg/s turn is 4 deg per frame at 15 Hz)
    yaw_starts_deg: tuple[float, ...] = (0.0, -5.0, 5.0)
    # the gait prior: a walker's trunk sways ~2-3 cm sideways per step (assumed from the
    # ~4-5 cm lateral sway of the centre of mass); matched cells sit within ~2 cm of a surface
    lateral_sigma_m: float = 0.03
    point_sigma_m: float = 0.02
    stop_step: float = 1e-4  # metres / radians: converged
    good_fit: float = 0.7  # share of matched cells that makes the first start good enough
    # a translation direction held by less than this share of the matched normals is free
    # (only walls along the walking direction): the prediction is kept then
    min_constraint: float = 0.05


def top_view_points(points_g: np.ndarray, occupied: np.ndarray, step: int = 3,
                    y_range: tuple[float, float] = (0.1, 2.0)) -> np.ndarray:
    """(N, 2) [x, z]: a virtual laser scan of the occupied space, one point per ``step`` image columns.

    Each column's nearest occupied point 0.1-2 m above the floor: the outline of what stands
    around the camera, as a 2-D laser scanner would see it. An outline (not the filled top
    view, where a seat or a table top is an area that matches itself at any small shift)
    is what scan matching can register.
    """
    pts = points_g[:, ::step]
    occ = occupied[:, ::step]
    with np.errstate(invalid="ignore"):
        ok = occ & (pts[..., 1] > y_range[0]) & (pts[..., 1] < y_range[1])
    rng = np.where(ok, pts[..., 0] ** 2 + pts[..., 2] ** 2, np.inf)
    row = np.argmin(rng, axis=0)
    cols = np.arange(rng.shape[1])
    keep = np.isfinite(rng[row, cols])
    return pts[row[keep], cols[keep]][:, [0, 2]].astype(np.float64)


def surface_normals(pts: np.ndarray, tree: cKDTree, k: int = 6) -> np.ndarray:
    """(N, 2) unit normals of a top-view point set: the least-spread direction of each point's k neighbours."""
    k = min(k, len(pts))
    _, idx = tree.query(pts, k=k)
    nb = pts[idx]
    c = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", c, c)
    _, vecs = np.linalg.eigh(cov)
    return vecs[:, :, 0]


def _gauss_newton(src, tree, dst, normals, x, p: RegistrationParams, prior: np.ndarray | None = None):
    """Point-to-line ICP from x = (dx, dz, dyaw); returns x, inlier count, mean |residual|, J^T J.

    ``prior`` (x, z, yaw) adds the walker's gait: no sideways step (sigma ``lateral_sigma_m``
    across the heading), which separates a turn from a sideways shift of far points.
    """
    limit = p.max_match_m
    jtj = np.zeros((3, 3))
    n_in, res = 0, np.inf
    for it in range(p.iterations):
        c, s = math.cos(x[2]), math.sin(x[2])
        rot = np.array([[c, s], [-s, c]])
        moved = src @ rot.T + x[:2]
        dist, idx = tree.query(moved, distance_upper_bound=limit)
        good = np.isfinite(dist)
        n_in = int(good.sum())
        if n_in < p.min_points:
            return x, n_in, np.inf, jtj
        n = normals[idx[good]]
        r = np.einsum("ij,ij->i", n, moved[good] - dst[idx[good]])
        d_rot = np.array([[-s, c], [-c, -s]])
        dp = src[good] @ d_rot.T
        jac = np.column_stack([n[:, 0], n[:, 1], np.einsum("ij,ij->i", n, dp)])
        jtj = jac.T @ jac
        rhs = -jac.T @ r
        if prior is not None:
            side = np.array([math.cos(prior[2]), -math.sin(prior[2]), 0.0])
            w2 = n_in * (p.point_sigma_m / p.lateral_sigma_m) ** 2
            jtj = jtj + w2 * np.outer(side, side)
            rhs = rhs - w2 * side * float(side @ (x - prior))
        step = np.linalg.solve(jtj + 1e-6 * np.eye(3), rhs)
        x = x + step
        res = float(np.abs(r).mean())
        if it == p.iterations // 2:
            limit = max(p.max_match_m / 3.0, 2 * p.cell_m)
        if np.abs(step).max() < p.stop_step:
            break
    return x, n_in, res, jtj


def register_2d(src: np.ndarray, dst_tree: cKDTree | None, dst: np.ndarray, dst_normals: np.ndarray | None,
                guess: np.ndarray, p: RegistrationParams) -> tuple[np.ndarray, bool]:
    """Refine ``guess`` = (x, z, yaw) so that ``src`` (this frame's top view) lies on ``dst`` (world).

    Point-to-line ICP (Gauss-Newton on the distances along ``dst``'s normals), so a wall only
    holds the motion across it, not along it; started from several headings around the guess
    (a turn moves far points by more than the match radius) and the start with the most
    matched points wins. Untrusted (the guess is returned) when too few points match or the
    geometry leaves a direction free (one straight wall, an empty room).
    """
    if dst_tree is None or dst_normals is None or len(src) < p.min_points or len(dst) < p.min_points:
        return guess, False
    best = None
    for off in p.yaw_starts_deg:
        x0 = np.array(guess, dtype=np.float64)
        x0[2] += math.radians(off)
        x, n_in, res, jtj = _gauss_newton(src, dst_tree, dst, dst_normals, x0, p, np.asarray(guess, float))
        if not np.isfinite(res):
            continue
        key = (n_in - 4.0 * len(src) * res)  # inliers, penalised by the misfit
        if best is None or key > best[0]:
            best = (key, x, n_in, jtj)
        if off == p.yaw_starts_deg[0] and n_in >= p.good_fit * len(src) and res < p.point_sigma_m:
            break  # the prediction's start fits: no need to try other headings
    if best is None:
        return guess, False
    _, x, n_in, jtj = best
    ev = np.linalg.eigvalsh(jtj[:2, :2])
    if ev[0] < p.min_constraint * n_in:
        return guess, False
    return x, True


class PoseTracker:
    """Smoothed ground pose plus top-view odometry; see the module docstring."""

    def __init__(self, params: PoseParams | None = None, reg: RegistrationParams | None = None):
        self.p = params or PoseParams()
        self.reg = reg or RegistrationParams()
        self.smoothed: Pose | None = None
        self.world: WorldPose | None = None
        self._prev_pts_w: np.ndarray | None = None
        self._prev_tree: cKDTree | None = None
        self._prev_normals: np.ndarray | None = None
        self._velocity = np.zeros(3)  # world dx, dz, dyaw per frame

    def update_ground(self, pose: Pose | None) -> tuple[Pose | None, bool, list[str]]:
        """The pose to use for this frame, whether it is this frame's own, and warnings."""
        warnings: list[str] = []
        if pose is not None and self.smoothed is not None:
            jump_h = abs(pose.height_m - self.smoothed.height_m)
            jump_a = max(abs(pose.pitch_deg - self.smoothed.pitch_deg), abs(pose.roll_deg - self.smoothed.roll_deg))
            if jump_h > self.p.max_jump_m or jump_a > self.p.max_jump_deg:
                warnings.append(f"ground plane jumped by {jump_h:.2f} m / {jump_a:.1f} deg: kept the last good pose")
                return self.smoothed, False, warnings
        if pose is None:
            if self.smoothed is not None:
                warnings.append("no ground in this frame: kept the last good camera pose")
            return self.smoothed, False, warnings
        if self.smoothed is None:
            self.smoothed = pose
        else:
            a = self.p.alpha
            s = self.smoothed
            self.smoothed = Pose(s.height_m + a * (pose.height_m - s.height_m),
                                 s.pitch_deg + a * (pose.pitch_deg - s.pitch_deg),
                                 s.roll_deg + a * (pose.roll_deg - s.roll_deg))
        return self.smoothed, True, warnings

    def update_motion(self, pose: Pose, own_ground: bool, top_xz: np.ndarray) -> WorldPose:
        """Register this frame's top view to the last one and return the camera's world pose."""
        if self.world is None:
            wp = WorldPose(0.0, 0.0, 0.0, pose, own_ground, False)
        else:
            prev = self.world
            pred = np.array([prev.x_m, prev.z_m, prev.yaw_rad]) + self._velocity
            # src (this frame's ground [x, z]) -> world: rotate by -yaw... expressed as the
            # guess (x, z, yaw) of this frame in the world
            est, ok = register_2d(top_xz, self._prev_tree, self._prev_pts_w if self._prev_pts_w is not None
                                  else np.empty((0, 2)), self._prev_normals, pred, self.reg)
            new = est if ok else pred
            step = new - np.array([prev.x_m, prev.z_m, prev.yaw_rad])
            # constant-velocity prior, smoothed so that one bad registration does not set it
            self._velocity = 0.5 * self._velocity + 0.5 * step if ok else self._velocity
            wp = WorldPose(float(new[0]), float(new[1]), float(new[2]), pose, own_ground, bool(ok))
        self.world = wp
        if len(top_xz):
            pts_w = wp.to_world_xz(top_xz)
            self._prev_pts_w = pts_w
            self._prev_tree = cKDTree(pts_w)
            self._prev_normals = surface_normals(pts_w, self._prev_tree) if len(pts_w) >= 3 else None
        return wp


# --------------------------------------------------------------------------- labels


@dataclass(frozen=True)
class EvidenceParams:
    """How per-frame label decisions add up (each default with its reason)."""

    # evidence of one frame fades to 1/e over ~7 observations (0.85^7 = 0.32): a label can
    # still change within half a second at 15 Hz when the object really is something else
    decay: float = 0.85
    # a label must lead the current one by this factor (hysteresis) ...
    switch_ratio: float = 2.0
    # ... and have at least this much evidence (two agreeing frames): one odd frame never flips it
    min_evidence: float = 1.8
    # a "none" vote (no class reached the paper's 0.85, or a rule said no) counts this much
    # of a label's: a partial view (an object entering the image, cut by its edge) fails
    # the threshold far more often than it shows a different object, so a run of such frames
    # should not unlabel a chair decided over many views. Tuned on seeds 10, 11 of
    # benchmarks/stream.py (0.6 and 1.4 m/s), reported on seeds never tuned on
    none_weight: float = 0.5
    # the lead a label needs over "none" (no label shown) to replace it; None: switch_ratio.
    # 1.0 (a label shows once it out-votes "none") was tried on the dev walks (seeds 10-11,
    # benchmarks/stream.py --none-switch-ratio 1): right-label share 0.833 -> 0.85 median,
    # 0.641 -> 0.713 worst, flips 9 -> 10; not the default (README, Streams)
    none_switch_ratio: float | None = None


NONE_LABEL = "__none__"


class LabelEvidence:
    """Decayed votes of the per-frame label decisions (the paper's thresholded label, or none)."""

    def __init__(self, params: EvidenceParams | None = None):
        self.p = params or EvidenceParams()
        self.scores: dict[str, float] = {}
        self.probs: dict[str, float] = {}
        self.current: str | None = None  # NONE_LABEL, a label, or None = undecided
        self.n = 0

    def absorb(self, other: LabelEvidence) -> None:
        """Add another track's votes (a young track found to be this remembered one)."""
        for k, v in other.scores.items():
            self.scores[k] = self.scores.get(k, 0.0) + v
        self.n += other.n
        if self.current is None:
            self.current = other.current

    def add(self, label: str | None, prob: float | None) -> None:
        key = NONE_LABEL if label is None else label
        for k in self.scores:
            self.scores[k] *= self.p.decay
        self.scores[key] = self.scores.get(key, 0.0) + (self.p.none_weight if key == NONE_LABEL else 1.0)
        if prob is not None and label is not None:
            self.probs[key] = prob if key not in self.probs else 0.7 * self.probs[key] + 0.3 * prob
        self.n += 1
        best = max(self.scores, key=self.scores.get)
        if best == self.current or self.scores[best] < self.p.min_evidence:
            return
        ratio = self.p.switch_ratio
        if self.current == NONE_LABEL and self.p.none_switch_ratio is not None:
            ratio = self.p.none_switch_ratio
        if self.current is None or self.scores[best] >= ratio * self.scores.get(self.current, 0.0):
            self.current = best

    @property
    def label(self) -> str | None:
        return None if self.current in (None, NONE_LABEL) else self.current

    @property
    def prob(self) -> float | None:
        return None if self.label is None else round(float(self.probs.get(self.label, 0.0)), 4)


# --------------------------------------------------------------------------- tracks


@dataclass
class Observation:
    """One frame's segment in the world frame (what the tracker needs of it)."""

    segment_index: int
    centroid_w: np.ndarray  # (3,) x, y, z world
    footprint_w: np.ndarray  # (M, 2) world [x, z]
    area_m2: float
    height_m: float
    min_y_m: float
    height_class: int
    area_class: int
    n_points: int


@dataclass(frozen=True)
class TrackParams:
    """Association and persistence (each default with its reason)."""

    # a segment within max(gate_m, gate_frac * object size) of a track's centroid is that track:
    # 0.5 m is above a frame's motion (9 cm at 1.4 m/s and 15 Hz) plus centroid shifts as the
    # visible part of a piece of furniture changes with the view
    gate_m: float = 0.5
    gate_frac: float = 0.5
    confirm_hits: int = 2  # seen in two frames before it goes on the display (one-frame noise never does)
    occlusion_s: float = 1.0  # kept this long unseen (someone walks between, the view turns briefly)
    # the shown footprint moves when the estimate moved more than this (half a Graphiti pin
    # row = 4 cm of floor over 0.8-4.0 m; jitter below it only flips edge pins) ...
    move_m: float = 0.06
    # ... or its area changed by more than this fraction
    area_change: float = 0.25
    centroid_alpha: float = 0.35  # smoothing of the centroid estimate
    # height and area classes: majority of the last observations; the footprint: hull of the
    # last observations' footprints (9 frames = 0.6 s at 15 Hz)
    class_window: int = 9
    # the union of views is used while it stays within 1.5 x the largest single view (the
    # views of one compact object overlap; a wall seen from two sides does not)
    union_max_ratio: float = 1.5
    # a track unseen for longer than occlusion_s leaves the display but is remembered this
    # long: furniture does not move, so a segment that comes back where a remembered track
    # was (the walker looked away and back) is that track again, with its label evidence.
    # Without it, every return starts a new track with no votes, shown unlabelled for half a
    # second: most of the stream's label flips on the rendered walks (tuning seeds 10, 11 of
    # benchmarks/stream.py). 20 s (twice a rendered walk) is a bound, not a measured optimum:
    # odometry drift grows with time and moves the remembered position against the 0.5 m gate
    memory_s: float = 20.0


@dataclass
class Track:
    id: int
    centroid_w: np.ndarray
    shown_centroid_w: np.ndarray
    shown_footprint_w: np.ndarray
    shown_area: float
    first_t: float
    last_t: float
    hits: int = 1
    evidence: LabelEvidence = field(default_factory=LabelEvidence)
    height_classes: list[int] = field(default_factory=list)
    area_classes: list[int] = field(default_factory=list)
    height_m: float = 0.0
    min_y_m: float = 0.0
    n_classified: int = 0
    last_classified_frame: int = -1
    seen_now: bool = True
    recent_footprints: list = field(default_factory=list)
    recent_areas: list = field(default_factory=list)
    segment_index: int | None = None  # this frame's segment, when seen
    confirmed_t: float | None = None
    revived_t: float | None = None  # when it last came back from the remembered tracks

    @property
    def confirmed(self) -> bool:
        return self.confirmed_t is not None

    @property
    def height_class(self) -> int:
        return int(np.bincount(self.height_classes, minlength=3).argmax()) if self.height_classes else 0

    @property
    def area_class(self) -> int:
        return int(np.bincount(self.area_classes, minlength=3).argmax()) if self.area_classes else 1


def _hull(points: np.ndarray) -> np.ndarray:
    """(M, 2) convex hull of [x, z] points (counter-clockwise as cv2 returns it)."""
    import cv2

    h = cv2.convexHull(points.astype(np.float32).reshape(-1, 1, 2)).reshape(-1, 2)
    return h.astype(np.float64)


def _poly_centroid(poly: np.ndarray) -> np.ndarray:
    """Area centroid of a polygon (its vertex mean when degenerate)."""
    x, z = poly[:, 0], poly[:, 1]
    cross = x * np.roll(z, -1) - np.roll(x, -1) * z
    a = cross.sum() / 2.0
    if abs(a) < 1e-9:
        return poly.mean(axis=0)
    return np.array([((x + np.roll(x, -1)) * cross).sum() / (6 * a), ((z + np.roll(z, -1)) * cross).sum() / (6 * a)])


def _inside(poly: np.ndarray, pt: np.ndarray) -> bool:
    """Whether [x, z] point ``pt`` lies inside (or on) polygon ``poly``."""
    import cv2

    if len(poly) < 3:
        return False
    return cv2.pointPolygonTest(poly.astype(np.float32).reshape(-1, 1, 2), (float(pt[0]), float(pt[1])), False) >= 0


def _poly_area(poly: np.ndarray) -> float:
    x, z = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(z, 1)) - np.dot(z, np.roll(x, 1))))


class Tracker:
    """World-frame tracks of segments; see the module docstring."""

    def __init__(self, params: TrackParams | None = None, evidence: EvidenceParams | None = None):
        self.p = params or TrackParams()
        self.evidence_params = evidence or EvidenceParams()
        self.tracks: list[Track] = []
        self.lost: list[Track] = []  # unseen beyond occlusion_s, remembered for memory_s
        self._next_id = 0

    def _cost(self, tracks: list[Track], obs: list[Observation]) -> np.ndarray:
        """Centroid distance where an observation is gated to a track, else 1e6.

        Gated: within max(gate_m, gate_frac * size) of the track's centroid, or the track's
        centroid inside the observation's footprint, or the observation's inside the track's
        shown footprint. The footprint tests keep a track when its segment merges with a
        neighbour or splits (merge_pieces): the centroid jumps by half the merged size, the
        object is still there."""
        p = self.p
        cost = np.full((len(tracks), len(obs)), 1e6)
        for i, tr in enumerate(tracks):
            tc = tr.centroid_w[[0, 2]]
            for j, o in enumerate(obs):
                oc = o.centroid_w[[0, 2]]
                d = float(np.hypot(*(tc - oc)))
                gate = max(p.gate_m, p.gate_frac * math.sqrt(max(o.area_m2, tr.shown_area)))
                if d <= gate or (d <= 3 * gate and (_inside(o.footprint_w, tc) or _inside(tr.shown_footprint_w, oc))):
                    cost[i, j] = d
        return cost

    def update(self, obs: list[Observation], t: float) -> list[Track]:
        """Match this frame's observations to tracks; returns the tracks alive after it."""
        p = self.p
        for tr in self.tracks:
            tr.seen_now = False
            tr.segment_index = None
        matched_obs: set[int] = set()
        young: dict[int, int] = {}  # observation -> the young track that took it
        for r, c in self._match(self.tracks, obs):
            tr = self.tracks[r]
            self._absorb(tr, obs[c], t)
            matched_obs.add(c)
            if tr.revived_t is None and t - tr.first_t <= p.occlusion_s:
                young[c] = r
        self.lost = [tr for tr in self.lost if t - tr.last_t <= p.memory_s]
        # remembered tracks come back with their id and label evidence: for a segment no track
        # took, or one taken by a track born less than occlusion_s ago (an object coming back
        # into view edge first is often a new track a few frames before it is close enough to
        # its remembered self); such a young track hands its votes over and ends
        cand = [j for j in range(len(obs)) if j not in matched_obs or j in young]
        retired: set[int] = set()
        if cand and self.lost:
            revived = []
            for r, c in self._match(self.lost, [obs[j] for j in cand]):
                tr, j = self.lost[r], cand[c]
                # the remembered footprint carries the odometry drift since: this view's
                tr.recent_footprints, tr.recent_areas = [], []
                tr.shown_area = 0.0
                tr.revived_t = t
                self._absorb(tr, obs[j], t)
                if j in young:
                    tr.evidence.absorb(self.tracks[young[j]].evidence)
                    retired.add(young[j])
                revived.append(r)
                matched_obs.add(j)
            self.tracks = [tr for i, tr in enumerate(self.tracks) if i not in retired]
            self.tracks += [self.lost[r] for r in revived]
            self.lost = [tr for i, tr in enumerate(self.lost) if i not in set(revived)]
        for j, o in enumerate(obs):
            if j not in matched_obs:
                self.tracks.append(self._new(o, t))
        keep = []
        for tr in self.tracks:
            if t - tr.last_t <= p.occlusion_s:
                keep.append(tr)
            elif tr.confirmed:
                self.lost.append(tr)
        self.tracks = keep
        return self.tracks

    def _match(self, tracks: list[Track], obs: list[Observation]) -> list[tuple[int, int]]:
        if not tracks or not obs:
            return []
        cost = self._cost(tracks, obs)
        rows, cols = linear_sum_assignment(cost)
        return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if cost[r, c] < 1e6]

    def _new(self, o: Observation, t: float) -> Track:
        tr = Track(id=self._next_id, centroid_w=o.centroid_w.copy(), shown_centroid_w=o.centroid_w.copy(),
                   shown_footprint_w=o.footprint_w.copy(), shown_area=o.area_m2, first_t=t, last_t=t,
                   evidence=LabelEvidence(self.evidence_params), height_classes=[o.height_class],
                   area_classes=[o.area_class], height_m=o.height_m, min_y_m=o.min_y_m,
                   segment_index=o.segment_index, recent_footprints=[o.footprint_w],
                   recent_areas=[o.area_m2])
        self._next_id += 1
        if self.p.confirm_hits <= 1:
            tr.confirmed_t = t
        return tr

    def _absorb(self, tr: Track, o: Observation, t: float) -> None:
        p = self.p
        a = p.centroid_alpha
        tr.centroid_w = tr.centroid_w + a * (o.centroid_w - tr.centroid_w)
        tr.hits += 1
        tr.last_t = t
        tr.seen_now = True
        tr.segment_index = o.segment_index
        if tr.confirmed_t is None and tr.hits >= p.confirm_hits:
            tr.confirmed_t = t
        tr.height_classes = (tr.height_classes + [o.height_class])[-p.class_window:]
        tr.area_classes = (tr.area_classes + [o.area_class])[-p.class_window:]
        tr.height_m += a * (o.height_m - tr.height_m)
        tr.min_y_m += a * (o.min_y_m - tr.min_y_m)
        # the footprint estimate: the hull of the last observations' footprints (a view that
        # cuts the object, or turns, shows a part of it; the union of recent parts does not
        # shrink and shift with every frame), adopted for display only when it moved or
        # changed size by more than the noise
        tr.recent_footprints = (tr.recent_footprints + [o.footprint_w])[-p.class_window:]
        tr.recent_areas = (tr.recent_areas + [o.area_m2])[-p.class_window:]
        hull = _hull(np.concatenate(tr.recent_footprints))
        area = _poly_area(hull)
        if area > p.union_max_ratio * max(tr.recent_areas):
            # the views do not overlap (a wall corner seen from two sides: its hull would cover
            # the floor inside the corner): this view alone
            hull, area = o.footprint_w, o.area_m2
        centre = _poly_centroid(hull)
        moved = float(np.hypot(*(centre - tr.shown_centroid_w[[0, 2]])))
        ratio = area / tr.shown_area if tr.shown_area > 0 else np.inf
        if moved > p.move_m or not (1 - p.area_change <= ratio <= 1 + p.area_change):
            tr.shown_footprint_w = hull
            tr.shown_centroid_w = np.array([centre[0], tr.centroid_w[1], centre[1]])
            tr.shown_area = area

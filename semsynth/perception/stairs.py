"""Stair flights by their geometry: a run of level treads, each one riser above (or below) the last.

A flight is the one thing on a walk whose miss is worst, and the network alone cannot be
trusted with it (a whiteboard and a row of cupboards came out as stairs at p = 0.91-0.97 on
the real frames, and a descending flight is no segment at all: it lies below the floor).
:func:`find_treads` looks in a cloud for what makes stairs stairs: at least two horizontal
surfaces, one riser apart in height and one tread apart along the floor, in a consistent
direction. Its numbers are building-code ranges, not fits to any frame:

* riser 0.10-0.23 m: IBC 1011.5.2 allows 102-178 mm, IRC R311.7.5.1 up to 196 mm; 0.23 m
  leaves room for one riser of pose error (a 2 degree pitch error over 1 m of run);
* tread (run) 0.15-0.60 m between successive treads' near edges or centres in top view:
  IRC R311.7.5.2 asks for at least 254 mm of run, IBC 279 mm; 0.15 m lets a flight be seen
  up to ~55 degrees off its axis, 0.60 m is a shallow public flight's run plus noise;
* the tread nearest the floor lies 0.6-1.6 risers from it (a flight stands on the floor);
* risers of one flight agree within 35 % (codes allow 9.5 mm of variation within a flight;
  the rest is sensor noise on short visible treads).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RISER_M = (0.10, 0.23)
RUN_M = (0.15, 0.60)
RISER_SPREAD = 1.35  # largest / smallest riser of one flight
BIN_M = 0.01  # height histogram bins
HALF_WINDOW_BINS = 2  # a tread's window: +- 2 cm (one Kinect v1 noise sigma at 3.7 m)
RING_BINS = (4, 10)  # its background: the bins 4-10 cm above and below
# a tread holds this many times the density of its ring (a vertical surface spreads its
# points evenly over the heights, a level one heaps them within its window)
PEAK_GAIN = 2.5
MIN_TREAD_POINTS = 40  # and at least this many points, and this share of the cloud
MIN_TREAD_SHARE = 0.015
LEVEL_BAND_M = 0.03  # points within this of a tread's height belong to it
MAX_FIRST_RISERS = 1.6  # see find_treads
MAX_POINTS = 8000  # find_treads looks at most at this many points of a cloud
# A stairwell (below the floor) is at least this wide across its run on its widest tread
# seen (5th-95th percentile of its points): IRC R311.7.1 asks 0.9 m (36 in); 0.6 m leaves
# room for a flight the image's side cuts. Measured on the rendered rooms 910000-910059
# and 920000-920059: true stairwells 0.73-1.36 m, and the one false one (a floor taken at a
# bed's top, 920023, two "treads" beside a night stand) 0.52 m.
MIN_STAIRWELL_WIDTH_M = 0.6
# level_mask: a surface is level when it rises less than 0.35 m per metre (20 degrees)
# towards the point LEVEL_STEP_PX rows above it or the one as far below it (either side);
# Kinect v1 noise on a tread at 3 m tilts it by ~0.1-0.2 (assumed from sigma_z = 1.425e-3 z^2
# over a ~10 cm run), a riser is vertical. One side is enough because a stairwell seen from
# its top shows each tread as a strip only ~5-10 rows tall (the nose above hides the rest:
# a 0.17 m riser seen 35 degrees down hides ~0.24 m of a 0.28 m run), so a test over both
# sides (4 rows up AND 4 down, as it was) found 0-1 % of the tread pixels level on 6 of the
# 20 stairwells of rendered rooms 910000-910059 and 920000-920059 (all sensors), and those
# flights were lost. Measured there: one side at 4 rows finds 15 of the 20 flights (in all
# hole pixels), at 3 rows 17, against 11 for both sides at 4.
LEVEL_STEP_PX = 3
MAX_TILT = 0.35


@dataclass(frozen=True)
class Treads:
    """The treads found in one cloud, lowest first, and whether they make a flight."""

    levels_m: tuple[float, ...] = ()  # tread heights above the floor (negative: below)
    centres_m: tuple[tuple[float, float], ...] = ()  # each tread's (x, z) centre
    flight: bool = False
    why: str = ""
    riser_m: float | None = None
    notes: list[str] = field(default_factory=list)
    # a level surface one riser off the floor (0.10-0.23 m up, or down): a first step
    first_step: bool = False

    @property
    def direction(self) -> str | None:
        """"up" for treads above the floor, "down" below it, None if no flight."""
        if not self.flight:
            return None
        return "down" if np.mean(self.levels_m) < 0 else "up"


# offsets of a bin's ring in the counts padded by RING_BINS[1] zeros either side
_RING = np.r_[0 : RING_BINS[1] - RING_BINS[0] + 1, RING_BINS[1] + RING_BINS[0] : 2 * RING_BINS[1] + 1]


def tread_levels(y: np.ndarray) -> list[float]:
    """Heights of the level surfaces in a cloud's heights ``y``.

    A level surface heaps its points at one height; a vertical one spreads them evenly.
    Each 1 cm bin's window (+- 2 cm) is compared with the ring around it (4-10 cm away on
    both sides): a tread holds PEAK_GAIN times the ring's density, and is the largest
    window within 4 cm.
    """
    y = np.asarray(y, dtype=np.float64)
    if not np.isfinite(y.sum()):  # NaN and inf propagate through the sum: one pass when clean
        y = y[np.isfinite(y)]
    if len(y) < 2 * MIN_TREAD_POINTS:
        return []
    lo = float(y.min()) - RING_BINS[1] * BIN_M
    nb = int(np.ceil((float(y.max()) - lo) / BIN_M)) + RING_BINS[1] + 1
    need = max(MIN_TREAD_POINTS, MIN_TREAD_SHARE * len(y))
    r0, r1 = RING_BINS
    w = 2 * HALF_WINDOW_BINS + 1
    # the counts with r1 zero bins either side (the ring's padding; bins below lo are empty)
    padded = np.zeros(nb + 2 * r1)
    padded[r1 : r1 + nb] = np.bincount(((y - lo) / BIN_M).astype(np.int64), minlength=nb)
    csum = np.concatenate([[0.0], np.cumsum(padded)])
    # each bin's window (+- HALF_WINDOW_BINS): a difference of the running sum (integers: exact)
    window = csum[r1 + HALF_WINDOW_BINS + 1 : r1 + HALF_WINDOW_BINS + 1 + nb] - csum[r1 - HALF_WINDOW_BINS : r1 - HALF_WINDOW_BINS + nb]
    if not (window >= need).any():  # no bin holds a tread's points: the common case, done cheaply
        return []
    # the ring's median for every bin at once, gathered from the zero-padded counts (bin i
    # sits at padded[r1 + i]; its ring at padded[i + _RING]); the median is the mean of the
    # two middle values (one for an odd count), as np.median takes it (integers: exact)
    ring = np.sort(padded[np.arange(nb)[:, None] + _RING], axis=1)
    m = _RING.size
    background = (ring[:, (m - 1) // 2] + ring[:, m // 2]) / 2 * w
    # the largest window within 4 bins either side (zeros beyond the ends)
    wp = np.concatenate([np.zeros(4), window, np.zeros(4)])
    peak_max = wp[np.arange(nb)[:, None] + np.arange(9)].max(axis=1)
    hits = np.flatnonzero((window >= need) & (window >= PEAK_GAIN * np.maximum(background, 1.0)) & (window >= peak_max))
    levels = []
    for i in hits:
        centre = lo + (i + 0.5) * BIN_M
        band = np.abs(y - centre) <= LEVEL_BAND_M
        levels.append(float(y[band].mean()))
    merged: list[float] = []
    for v in sorted(levels):
        if merged and v - merged[-1] < RISER_M[0] / 2:
            continue
        merged.append(v)
    return merged


def level_mask(points_g: np.ndarray, step: int = LEVEL_STEP_PX, max_tilt: float = MAX_TILT) -> np.ndarray:
    """(H, W) bool over an organised ground-frame cloud (H, W, 3): the surface is level there.

    The tilt is measured from a point to the one ``step`` rows above it and to the one
    ``step`` rows below it (along the image's vertical, where a wall's height changes
    fastest): rise over horizontal run under ``max_tilt`` on either side. A stairwell's
    treads pass, its risers and the pit's walls do not.
    """
    out = np.zeros(points_g.shape[:2], dtype=bool)
    if points_g.shape[0] <= step:
        return out
    a, b = points_g[:-step], points_g[step:]
    rise = np.abs(a[..., 1] - b[..., 1])
    run = np.hypot(a[..., 0] - b[..., 0], a[..., 2] - b[..., 2])
    with np.errstate(invalid="ignore"):
        ok = rise <= max_tilt * run
    # level towards the pixel above or the one below: either side will do (see LEVEL_STEP_PX)
    out[:-step] |= ok
    out[step:] |= ok
    return out


def find_treads(points: np.ndarray, below_floor: bool = False) -> Treads:
    """Look for a flight in a ground-frame cloud (N, 3), x right, y up, z forward.

    ``below_floor``: the cloud is what lies under the floor plane (a stairwell): its treads
    are one riser, two risers, ... below the floor and run away from the camera. Pass the
    level points only (:func:`level_mask`) there: a pit's walls would bury the treads.
    """
    pts = np.asarray(points).reshape(-1, 3)
    # a strided subset keeps the spatial spread; 8000 points hold a tread of 1.5 % with 120
    pts = pts[:: -(-len(pts) // MAX_POINTS)] if len(pts) > MAX_POINTS else pts
    if not np.isfinite(pts).all():  # one pass over the whole array when clean (segments are)
        pts = pts[np.isfinite(pts).all(axis=1)]
    y = pts[:, 1].astype(np.float64)  # the heights decide; x and z are read only for a flight
    levels = [v for v in tread_levels(y) if (v < -RISER_M[0] / 2 if below_floor else v > RISER_M[0] / 2)]
    first = any(RISER_M[0] <= abs(v) <= RISER_M[1] for v in levels)
    if len(levels) < 2:
        return Treads(tuple(levels), why=f"{len(levels)} tread(s): a flight needs two or more", first_step=first)
    # the run of consecutive levels with riser-sized steps; the longest one wins
    best: list[float] = []
    run = [levels[0]]
    for v in levels[1:]:
        if RISER_M[0] <= v - run[-1] <= RISER_M[1]:
            run.append(v)
        else:
            best = max(best, run, key=len)
            run = [v]
    best = max(best, run, key=len)
    if len(best) < 2:
        return Treads(tuple(levels), why="no two treads one riser apart", first_step=first)
    risers = np.diff(best)
    if risers.max() > RISER_SPREAD * risers.min():
        return Treads(tuple(best), why="risers of unequal height", first_step=first)
    riser = float(risers.mean())
    # a flight rises from the floor: the tread nearest it is about one riser off it (1.6
    # allowed for noise and a short first riser). A bed's mattress with a pillow on it, a
    # bench's seat and arm, an armchair's seat, arms and back (rendered room 930047) are
    # "treads" 2.3-5 risers up. A flight whose first steps the image's bottom edge hides is
    # left to the network.
    k = abs(best[-1] if below_floor else best[0]) / riser
    pts = pts.astype(np.float64)
    if not 0.6 <= k <= MAX_FIRST_RISERS:
        return Treads(tuple(best), why=f"nearest tread {k:.2f} risers from the floor", riser_m=riser,
                      first_step=first)
    # each tread's near edge (10th percentile of its points' distance from the camera in top
    # view) lies one run beyond the last one's (stairs go away from a camera at their foot, a
    # stairwell's deeper treads lie farther from one at its top), or its centre does
    centres, edges = [], []
    for v in best:
        sel = np.abs(y - v) <= LEVEL_BAND_M
        xz = pts[sel][:, [0, 2]]
        centres.append(tuple(float(c) for c in xz.mean(axis=0)))
        edges.append(float(np.percentile(np.hypot(xz[:, 0], xz[:, 1]), 10)))
    # a turning flight (L-shaped, winders) runs across the view: then its treads' centres
    # move on while their near edges do not; either shift counts. Also for the upper bound:
    # a flight's last tread runs out onto a landing or the floor below, whose centre lies far
    # beyond (rendered stairwell 604, Kinect v2: centres 0.67 m on, near edges 0.25 m)
    edge_shift = np.abs(np.diff(edges))
    centre_shift = np.linalg.norm(np.diff(np.asarray(centres), axis=0), axis=1)
    lo_run, hi_run = np.maximum(edge_shift, centre_shift), np.minimum(edge_shift, centre_shift)
    if lo_run.min() < RUN_M[0] or hi_run.max() > RUN_M[1]:
        return Treads(tuple(best), tuple(centres),
                      why=f"treads {lo_run.min():.2f}-{hi_run.max():.2f} m apart along the view", riser_m=riser,
                      first_step=first)
    if below_floor:
        # across the run (perpendicular to the line through the treads' centres)
        c = np.asarray(centres)
        run_dir = c[0] - c[-1]
        run_dir = run_dir / max(float(np.linalg.norm(run_dir)), 1e-9)
        across = np.array([-run_dir[1], run_dir[0]])
        width = 0.0
        for v in best:
            proj = pts[np.abs(y - v) <= LEVEL_BAND_M][:, [0, 2]] @ across
            width = max(width, float(np.percentile(proj, 95) - np.percentile(proj, 5)))
        if width < MIN_STAIRWELL_WIDTH_M:
            return Treads(tuple(best), tuple(centres), why=f"stairwell {width:.2f} m wide", riser_m=riser,
                          first_step=first)
    return Treads(tuple(best), tuple(centres), flight=True, why="flight", riser_m=riser, first_step=first)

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

from semsynth.perception.quantile import median, percentile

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
# ... and at least this far off it: IBC 1011.5.2's least riser (102 mm) less 2 cm for the
# floor plane's and the level's error. Measured (dev rooms of rendered_rooms seeds 920000,
# 940000-980000): the nearest treads of the 48 flights up found 0.145 m or more off the
# floor, of the 43 stairwells 0.150 m or more below it; a bookshelf's plinth and bottom
# shelf (0.07 and 0.18 m, rendered room 970000, Kinect v1) made the one phantom flight.
MIN_FIRST_TREAD_M = 0.08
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
# hole pixels), at 3 rows 17, against 11 for both sides at 4. Since the cloud is smoothed
# first (LEVEL_SMOOTH_PX), 2 rows: see there.
LEVEL_STEP_PX = 2
MAX_TILT = 0.35
# The stairwells these numbers were measured on: the 38 in view (listed by the benchmark)
# in the stairs_down rooms of benchmarks/real_frames.py's rendered_rooms, seeds 920000,
# 940000, 950000 and 960000 (60 rooms each; all three sensor models); "flights" counts
# find_treads on each frame's level hole points.
# level_mask also asks for a level surface along the image's row, towards the point
# LEVEL_ROW_STEP_PX columns to its left or the one as far to its right. A pit's side walls
# pass the column test (seen at a grazing angle, the image column runs along the wall at a
# slope of cot(pitch) ~ 1.7 and the sensor noise, along the ray, adds run but little rise):
# 32 % of the side- and far-wall pixels there were "level", as many at each height as a
# tread strip holds, and buried the lower treads. Along a row a side wall falls as steeply
# as the ray (0.6-1.0 per metre at 30-45 degrees down) while a tread stays level over a
# flight's width (0.8-1.4 m, ~100+ columns). With the row test at 6, 10 and 16 columns the
# walls' level share fell to 7, 8 and 8 %, the treads kept 62, 65 and 66 % (68 % without),
# the flights 26 each (25 without).
LEVEL_ROW_STEP_PX = 10
# Both tests run on the cloud smoothed along the image's rows (smooth_rows: the mean over
# LEVEL_SMOOTH_PX columns of the points within SMOOTH_BAND_M of the point's height): a
# tread's edges run along the rows (a flight facing the camera, roll within a few degrees),
# so the mean does not mix treads, and it cuts the axial noise that makes a far wall at 4 m
# (Kinect v1 sigma ~ 2 cm) or any wall under the RealSense model look level. On the
# smoothed cloud the column test looks LEVEL_STEP_PX = 2 rows away: the thin strips a
# stairwell shows from a few metres keep more treads. Measured there (row test at 10):
# smoothing over 5, 9 and 13 columns with a column step of 2 rows found 29, 30 and 31
# flights (treads 78, 81 and 83 % level, walls 6, 4 and 4 %); 9 columns at a step of 3
# rows 30 (79 %, 3 %), at 1 row 28 (75 %, 9 %); no smoothing at 2 rows 26 (61 %, 11 %).
LEVEL_SMOOTH_PX = 9
# The band keeps flying pixels out of the mean (Kinect v2: half the pixels at a tread's
# nose mix it with the tread below, up to a riser, 0.10-0.23 m, off). End to end (the
# pipeline's stairs_down labels on the same 38 flights): a plain mean 30, a band of
# 3 cm 30 (the RealSense model's noise, sigma 1-3 cm, then leaves too few neighbours), 5 cm 31.
SMOOTH_BAND_M = 0.05

# descent_mask: a column's walk stops where the height rises this far over the lowest it
# has met (LEVEL_BAND_M, a tread's half-thickness in find_treads), and keeps at most this
# many rows of one level. Measured on the five Kinect v2 stairwells of the rendered rooms
# 920000 and 940000-970000 that the level test lost (920058, 940004, 940040, 940058,
# 970004; treads one row each, see descent_mask), on their smoothed heights: a cap of 3
# rows found 4 of them, 4 rows 2, no cap 1 (the lower floor's rows made the treads too
# small a share of the cloud); the raw heights instead of the smoothed lost a tread of
# 940058 to its flying pixels. A flight found so must show DESCENT_MIN_TREADS treads at
# even runs (even_flight). End to end (the rendered rooms 910000, 920000, 940000-980000,
# 60 each, 133 flights, and 420 pit rooms): 7 more flights labelled stairs_down (124 ->
# 131), none lost, no stairs on the pit rooms nor on the 280 frames without stairs.
DESCENT_BAND_M = 0.03
DESCENT_CAP_ROWS = 3
DESCENT_MIN_TREADS = 3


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
# offsets of a bin's +- 4 neighbours in the windows padded by 4 zeros either side
_PEAK = np.arange(9)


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
    return _finite_levels(y)


def _finite_levels(y: np.ndarray) -> list[float]:
    """:func:`tread_levels` of float64 heights known finite (find_treads has looked).

    The ring's median and the largest window near a bin are made only at the bins whose
    window holds a tread's points (``window >= need``, which a hit needs anyway): the same
    numbers bin for bin (integer counts), on a few dozen bins rather than every one
    (tests/test_stairs.py compares it with the form that made them for every bin)."""
    if len(y) < 2 * MIN_TREAD_POINTS:
        return []
    lo = float(y.min()) - RING_BINS[1] * BIN_M
    nb = int(np.ceil((float(y.max()) - lo) / BIN_M)) + RING_BINS[1] + 1
    need = max(MIN_TREAD_POINTS, MIN_TREAD_SHARE * len(y))
    r1, h = RING_BINS[1], HALF_WINDOW_BINS
    w = 2 * h + 1
    # the counts with r1 zero bins either side (the ring's padding; bins below lo are empty)
    padded = np.zeros(nb + 2 * r1)
    padded[r1 : r1 + nb] = np.bincount(((y - lo) / BIN_M).astype(np.int64), minlength=nb)
    csum = np.zeros(nb + 2 * r1 + 1)
    padded.cumsum(out=csum[1:])  # the method: numpy's function wrapper cost more than the sum
    # each bin's window (+- HALF_WINDOW_BINS): a difference of the running sum (integers: exact)
    window = csum[r1 + h + 1 : r1 + h + 1 + nb] - csum[r1 - h : r1 - h + nb]
    cand = (window >= need).nonzero()[0]
    if cand.size == 0:  # no bin holds a tread's points: the common case, done cheaply
        return []
    # the ring's median at those bins, gathered from the zero-padded counts (bin i sits at
    # padded[r1 + i]; its ring at padded[i + _RING]); the median is the mean of the two
    # middle values (one for an odd count), as np.median takes it (integers: exact)
    ring = padded[cand[:, None] + _RING]  # a copy: sorted in place
    ring.sort(axis=1)
    m = _RING.size
    background = (ring[:, (m - 1) // 2] + ring[:, m // 2]) / 2 * w
    # the largest window within 4 bins either side (zeros beyond the ends)
    wp = np.zeros(nb + 8)
    wp[4 : 4 + nb] = window
    peak_max = wp[cand[:, None] + _PEAK].max(axis=1)
    wc = window[cand]
    hits = cand[(wc >= PEAK_GAIN * np.maximum(background, 1.0)) & (wc >= peak_max)]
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


def level_mask(points_g: np.ndarray, step: int = LEVEL_STEP_PX, max_tilt: float = MAX_TILT,
               row_step: int | None = LEVEL_ROW_STEP_PX, smooth: int | None = LEVEL_SMOOTH_PX,
               fill: bool = False) -> np.ndarray:
    """(H, W) bool over an organised ground-frame cloud (H, W, 3): the surface is level there.

    The tilt is measured from a point to the one ``step`` rows above it and to the one
    ``step`` rows below it (along the image's vertical, where a wall's height changes
    fastest): rise over horizontal run under ``max_tilt`` on either side. A stairwell's
    treads pass, its risers and far wall do not. ``row_step``: the same test along the row,
    ``row_step`` columns to the left or right, must pass too: a pit's side walls, seen at a
    grazing angle, pass the column test but fall along the row as steeply as the ray does
    (see LEVEL_ROW_STEP_PX); None skips it. ``smooth``: both on the cloud averaged over this
    many columns of each row (LEVEL_SMOOTH_PX; None: the raw cloud). ``fill``: a point without
    a reading takes the nearest smoothed one's in its row within half the smoothing width
    (fill_rows), so a point is compared with the surface two rows away even where that pixel
    has no reading (a dark flight under the RealSense model keeps one pixel in four or five;
    see pipeline._add_stairwells, which asks for it only where readings are missing). Only
    points with a reading are called level.
    """
    seen = np.isfinite(points_g[..., 1])
    if smooth is not None and smooth > 1:
        points_g = level_cloud(points_g, smooth, fill)
    out = _level_towards(points_g, step, max_tilt, axis=0)
    if row_step is not None:
        out &= _level_towards(points_g, row_step, max_tilt, axis=1)
    return out & seen


def level_cloud(points_g: np.ndarray, smooth: int = LEVEL_SMOOTH_PX, fill: bool = False) -> np.ndarray:
    """The cloud :func:`level_mask` tests: smoothed along the rows (smooth_rows), and with
    ``fill`` the points without a reading given their row's nearest (fill_rows). For testing
    one cloud at several steps: ``level_mask(level_cloud(p), step, smooth=None)``."""
    out = smooth_rows(points_g, smooth)
    return fill_rows(out, smooth // 2) if fill else out


def fill_rows(points: np.ndarray, reach: int) -> np.ndarray:
    """(H, W, 3): each point without a reading (NaN height) given the nearest one's within
    ``reach`` columns of it in its row (the left one on a tie); NaN where none is. Along the
    row, as smooth_rows averages: a tread's edges run along the rows."""
    out = points.copy()
    missing = ~np.isfinite(out[..., 1])
    for k in range(1, min(reach, points.shape[1] - 1) + 1):
        if not missing.any():
            break
        for dst, src in ((np.s_[:, k:], np.s_[:, :-k]), (np.s_[:, :-k], np.s_[:, k:])):
            take = missing[dst] & np.isfinite(points[src][..., 1])
            out[dst][take] = points[src][take]
            missing[dst] &= ~take
    return out


def smooth_rows(points: np.ndarray, width: int, band: float = SMOOTH_BAND_M) -> np.ndarray:
    """(H, W, 3) float32: each point the mean of the points within ``width`` columns of it in
    its row whose height lies within ``band`` of its own: one surface's, not a flying
    pixel's (a plain mean over the row carried them into the three-row treads of rendered
    room 960004, Kinect v2, and lost its flight; see SMOOTH_BAND_M). NaN where the point
    itself has none (no reading stays no reading).

    The finite test per coordinate, the planes without a second copy and the NaNs written
    by copyto, not ``isfinite(points).all(axis=-1)`` (a reduction over an axis of three),
    astype copies and a boolean-mask assignment: the same float32 bits, 1.35-1.6 x faster
    (A/B thread time on the three level_mask boxes of the real Kinect chair frame, 445 x
    392 to 465 x 512: 71.5 -> 53 ms for the three)."""
    finite = np.isfinite(points[..., 0]) & np.isfinite(points[..., 1]) & np.isfinite(points[..., 2])
    # one contiguous (H, W) plane per coordinate, zero where there is no reading
    planes = [np.where(finite, points[..., c], np.float32(0.0)).astype(np.float32, copy=False) for c in range(3)]
    y = np.where(finite, planes[1], np.float32(np.inf))  # no reading: never within the band
    totals = [p.copy() for p in planes]  # the point itself (offset 0)
    count = finite.astype(np.float32)
    w = points.shape[1]
    for k in range(1, min(width // 2, w - 1) + 1):
        # columns c and c + k are each other's neighbours: one test for both directions
        with np.errstate(invalid="ignore"):
            ok = (np.abs(y[:, k:] - y[:, :-k]) <= band).astype(np.float32)
        for total, plane in zip(totals, planes, strict=True):
            total[:, :-k] += plane[:, k:] * ok
            total[:, k:] += plane[:, :-k] * ok
        count[:, :-k] += ok
        count[:, k:] += ok
    out = np.empty((*points.shape[:2], 3), dtype=np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        for c, total in enumerate(totals):
            np.divide(total, count, out=out[..., c])
    np.copyto(out, np.float32(np.nan), where=~finite[..., None])
    return out


def descent_mask(points_g: np.ndarray, within: np.ndarray, band: float = DESCENT_BAND_M,
                 cap: int = DESCENT_CAP_ROWS) -> np.ndarray:
    """(H, W) bool: in each image column, the pixels of ``within`` met walking up the image
    from the column's nearest one while the surface keeps going down, a stairwell's treads
    seen from its top. The level test (:func:`level_mask`) needs the pixel a row or two away
    to lie on the same tread; from a Kinect v2 at 512 x 424 a stairwell 2-3 m off shows each
    tread as a single row (rendered rooms 940040, 940058: treads at -0.19, -0.38, -0.57 m
    in consecutive rows, the lower floor beyond), so the test keeps 1-5 % of them. Here a
    column stops where the height rises more than ``band`` over the lowest it has met (the
    far wall begins) or where it leaves ``within`` on a reading (an object in the hole), and
    keeps at most ``cap`` rows of one level, so a landing or the lower floor beyond, tens of
    rows deep, does not outweigh the one-row treads in find_treads' height histogram (its
    tread share, MIN_TREAD_SHARE, is of the whole cloud). Rows without a reading are passed
    over. ``points_g``: the ground-frame cloud (H, W, 3), smoothed along the rows
    (:func:`level_cloud`) against noise."""
    h, w = within.shape
    y = points_g[..., 1]
    seen = np.isfinite(y)
    walking = np.zeros(w, dtype=bool)
    done = np.zeros(w, dtype=bool)
    lowest = np.full(w, np.inf)
    level = np.full(w, np.nan)
    rows_at_level = np.zeros(w, dtype=np.int64)
    out = np.zeros((h, w), dtype=bool)
    for r in range(h - 1, -1, -1):  # the image's bottom rows are the nearest
        inside = within[r] & seen[r]
        walking |= inside & ~done
        left = walking & ~within[r] & seen[r]
        with np.errstate(invalid="ignore"):
            rose = walking & inside & (y[r] > lowest + band)
            keep = walking & inside & ~rose
            same = keep & (np.abs(y[r] - level) <= band)
        rows_at_level = np.where(same, rows_at_level + 1, np.where(keep, 1, rows_at_level))
        level = np.where(keep & ~same, y[r], level)
        full = keep & (rows_at_level > cap)
        stop = left | rose | full
        done |= stop
        walking &= ~stop
        keep &= ~full
        out[r] = keep
        lowest = np.where(keep, np.minimum(lowest, y[r]), lowest)
    return out


def even_flight(treads: Treads, min_treads: int = DESCENT_MIN_TREADS, spread: float = RISER_SPREAD) -> bool:
    """A flight of at least ``min_treads`` treads whose runs (the distances between
    consecutive treads' centres in top view) are as even as its risers must be: what a
    flight found by :func:`descent_mask`'s walk must show. The walk keeps the hole's near
    edge, where a depth edge leaves mixed pixels between the floor and a pit's bottom; as a
    "tread" there (at -0.13 m over a 0.31-0.36 m pit) they made two-tread flights of 5 of
    the 420 pit rooms of benchmarks/real_frames.py --pits 60 (seeds 910000, 920000,
    940000-980000), and a three-tread one with runs of 0.18 and 0.55 m (940559)."""
    if not treads.flight or len(treads.levels_m) < min_treads or len(treads.centres_m) < 2:
        return False
    runs = np.linalg.norm(np.diff(np.asarray(treads.centres_m), axis=0), axis=1)
    return bool(runs.min() > 0 and runs.max() <= spread * runs.min())


def _level_towards(points_g: np.ndarray, step: int, max_tilt: float, axis: int) -> np.ndarray:
    """Level towards the point ``step`` pixels away along ``axis`` (0: rows, 1: columns), on either side."""
    out = np.zeros(points_g.shape[:2], dtype=bool)
    if points_g.shape[axis] <= step:
        return out
    if axis == 0:
        a, b = points_g[:-step], points_g[step:]
    else:
        a, b = points_g[:, :-step], points_g[:, step:]
    rise = np.abs(a[..., 1] - b[..., 1])
    run = np.hypot(a[..., 0] - b[..., 0], a[..., 2] - b[..., 2])
    with np.errstate(invalid="ignore"):
        ok = rise <= max_tilt * run
    # level towards the pixel on one side or the other: either will do (see LEVEL_STEP_PX)
    if axis == 0:
        out[:-step] |= ok
        out[step:] |= ok
    else:
        out[:, :-step] |= ok
        out[:, step:] |= ok
    return out


def find_treads(points: np.ndarray, below_floor: bool = False) -> Treads:
    """Look for a flight in a ground-frame cloud (N, 3), x right, y up, z forward.

    ``below_floor``: the cloud is what lies under the floor plane (a stairwell): its treads
    are one riser, two risers, ... below the floor and run away from the camera. Pass the
    level points only (:func:`level_mask`) there: a pit's walls would bury the treads.
    """
    pts, y = _tread_cloud(points)
    return _treads(pts, y, _finite_levels(y), below_floor)


def find_treads_many(clouds: list[np.ndarray]) -> list[Treads]:
    """``[find_treads(c) for c in clouds]`` (above the floor), the height histograms of all
    the clouds made in one pass (:func:`_levels_many`): the classification asks about ~10
    segments a frame, and most of each call was numpy's set-up on arrays of ~100 bins."""
    prepared = [_tread_cloud(c) for c in clouds]
    levels = _levels_many([y for _, y in prepared])
    return [_treads(pts, y, lv, False) for (pts, y), lv in zip(prepared, levels, strict=True)]


def _tread_cloud(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points find_treads looks at (at most MAX_POINTS, finite) and their float64 heights."""
    pts = np.asarray(points).reshape(-1, 3)
    # finite throughout (segments are): looked at over the whole cloud, contiguous as it
    # comes, before the striding (a pass over the strided subset took ~10 x as long here:
    # 57 against 6 us); where it is not, the subset is filtered as before
    clean = bool(np.isfinite(pts).all())
    # a strided subset keeps the spatial spread; 8000 points hold a tread of 1.5 % with 120
    pts = pts[:: -(-len(pts) // MAX_POINTS)] if len(pts) > MAX_POINTS else pts
    if not clean:
        pts = pts[np.isfinite(pts).all(axis=1)]
    return pts, pts[:, 1].astype(np.float64)  # the heights decide; x and z are read only for a flight


def _levels_many(ys: list[np.ndarray]) -> list[list[float]]:
    """``[_finite_levels(y) for y in ys]`` with the histograms, windows, rings and peaks of
    all the clouds in one set of numpy calls: each cloud's bins laid out after the last
    one's with its own zero padding (the ring's r1 bins, the peak's 4), so no bin sees
    another cloud's; the counts and their running sums are integers (exact in float64
    whatever they are added to), the rest the same operations bin for bin; each hit's level
    is the mean over its own cloud's heights as there (tests/test_stairs.py compares them)."""
    out: list[list[float]] = [[] for _ in ys]
    use = [k for k, y in enumerate(ys) if len(y) >= 2 * MIN_TREAD_POINTS]
    if not use:
        return out
    r1, h = RING_BINS[1], HALF_WINDOW_BINS
    w = 2 * h + 1
    n = np.array([len(ys[k]) for k in use], dtype=np.int64)
    heights = np.concatenate([ys[k] for k in use])
    first = np.cumsum(n) - n
    lo = np.minimum.reduceat(heights, first) - RING_BINS[1] * BIN_M
    nb = np.ceil((np.maximum.reduceat(heights, first) - lo) / BIN_M).astype(np.int64) + RING_BINS[1] + 1
    need = np.maximum(MIN_TREAD_POINTS, MIN_TREAD_SHARE * n)
    base = np.cumsum(nb + 2 * r1) - (nb + 2 * r1)  # each cloud's padded counts start here
    bins = ((heights - np.repeat(lo, n)) / BIN_M).astype(np.int64) + np.repeat(base + r1, n)
    padded = np.bincount(bins, minlength=int((nb + 2 * r1).sum())).astype(np.float64)
    csum = np.zeros(padded.size + 1)
    padded.cumsum(out=csum[1:])
    cloud = np.repeat(np.arange(len(use)), nb)  # each bin's cloud and its number there
    local = np.arange(int(nb.sum())) - np.repeat(np.cumsum(nb) - nb, nb)
    at = base[cloud] + local  # bin i of its cloud: padded[at + r1]
    window = csum[at + r1 + h + 1] - csum[at + r1 - h]
    cand = (window >= need[cloud]).nonzero()[0]
    if cand.size == 0:
        return out
    ring = padded[at[cand][:, None] + _RING]
    ring.sort(axis=1)
    m = _RING.size
    background = (ring[:, (m - 1) // 2] + ring[:, m // 2]) / 2 * w
    wbase = np.cumsum(nb + 8) - (nb + 8)  # each cloud's windows with 4 zeros either side
    wp = np.zeros(int((nb + 8).sum()))
    wp[wbase[cloud] + 4 + local] = window
    peak_max = wp[(wbase[cloud] + local)[cand][:, None] + _PEAK].max(axis=1)
    wc = window[cand]
    hits = cand[(wc >= PEAK_GAIN * np.maximum(background, 1.0)) & (wc >= peak_max)]
    levels: list[list[float]] = [[] for _ in use]
    for g in hits:  # in bin order within each cloud, as there
        c = int(cloud[g])
        y = ys[use[c]]
        centre = lo[c] + (local[g] + 0.5) * BIN_M
        band = np.abs(y - centre) <= LEVEL_BAND_M
        levels[c].append(float(y[band].mean()))
    for c, k in enumerate(use):
        merged: list[float] = []
        for v in sorted(levels[c]):
            if merged and v - merged[-1] < RISER_M[0] / 2:
                continue
            merged.append(v)
        out[k] = merged
    return out


def _treads(pts: np.ndarray, y: np.ndarray, raw_levels: list[float], below_floor: bool) -> Treads:
    """find_treads from its cloud (:func:`_tread_cloud`) and the cloud's levels."""
    levels = [v for v in raw_levels if (v < -RISER_M[0] / 2 if below_floor else v > RISER_M[0] / 2)]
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
    if abs(best[-1] if below_floor else best[0]) < MIN_FIRST_TREAD_M:
        return Treads(tuple(best), why=f"nearest tread {abs(best[-1] if below_floor else best[0]):.2f} m from the floor",
                      riser_m=riser, first_step=first)
    # each tread's near edge (10th percentile of its points' distance from the camera in top
    # view) lies one run beyond the last one's (stairs go away from a camera at their foot, a
    # stairwell's deeper treads lie farther from one at its top), or its centre does
    centres, edges, middles = [], [], []
    for v in best:
        sel = np.abs(y - v) <= LEVEL_BAND_M
        xz = pts[sel][:, [0, 2]]
        centres.append(tuple(float(c) for c in xz.mean(axis=0)))
        dist = np.hypot(xz[:, 0], xz[:, 1])
        edges.append(float(percentile(dist, 10)))
        middles.append(float(median(dist)))
    # a turning flight (L-shaped, winders) runs across the view: then its treads' centres
    # move on while their near edges do not; either shift counts. Also for the upper bound:
    # a flight's last tread runs out onto a landing or the floor below, whose centre lies far
    # beyond (rendered stairwell 604, Kinect v2: centres 0.67 m on, near edges 0.25 m)
    # Or the shift of their median distance: a handrail or a stringer at a tread's height
    # lies over the treads below it, and pulls that tread's near edge and centre back
    # towards the camera (rendered room 950044, Kinect v1: eight treads 0.17 m apart, the
    # upper ones' near edges 0.01-0.07 m apart); the median holds while strays are few.
    edge_shift = np.abs(np.diff(edges))
    centre_shift = np.linalg.norm(np.diff(np.asarray(centres), axis=0), axis=1)
    middle_shift = np.abs(np.diff(middles))
    lo_run = np.maximum(np.maximum(edge_shift, centre_shift), middle_shift)
    hi_run = np.minimum(edge_shift, centre_shift)
    if lo_run.min() < RUN_M[0] or hi_run.max() > RUN_M[1]:
        return Treads(tuple(best), tuple(centres),
                      why=f"treads {lo_run.min():.2f}-{hi_run.max():.2f} m apart along the view", riser_m=riser,
                      first_step=first)
    if below_floor and middles[0] <= middles[-1]:
        # seen from its top (its treads below the floor the camera stands on), a flight's
        # deepest tread lies farther from the camera than its top one (its median distance);
        # the runs above are taken either way. A shallow pit's far wall, level in a heap of
        # its noisy pixels one "riser" over the pit's floor, lies beyond that floor: a 0.32 m
        # pit at 3.3 m under Kinect v1 (pit rooms 961033, 981057: "treads" at -0.12 and
        # -0.32 m with the 1-row level test, see pipeline.STAIRWELL_STEPS_PX). Measured on
        # the rendered rooms of STAIRWELL_STEPS_PX: no stairwell found there fails it.
        return Treads(tuple(best), tuple(centres), why="the deepest tread lies nearer than the top one",
                      riser_m=riser, first_step=first)
    if below_floor:
        # across the run (perpendicular to the line through the treads' centres)
        c = np.asarray(centres)
        run_dir = c[0] - c[-1]
        run_dir = run_dir / max(float(np.linalg.norm(run_dir)), 1e-9)
        across = np.array([-run_dir[1], run_dir[0]])
        width = 0.0
        for v in best:
            proj = pts[np.abs(y - v) <= LEVEL_BAND_M][:, [0, 2]] @ across
            width = max(width, float(percentile(proj, 95) - percentile(proj, 5)))
        if width < MIN_STAIRWELL_WIDTH_M:
            return Treads(tuple(best), tuple(centres), why=f"stairwell {width:.2f} m wide", riser_m=riser,
                          first_step=first)
    return Treads(tuple(best), tuple(centres), flight=True, why="flight", riser_m=riser, first_step=first)


# A stairwell's lowest level is its landing (or the lower floor) when it is seen this many
# times deeper along the run (10th-90th percentile) than the median of the treads above
# it. Measured on the 32 flights find_treads finds among the 38 stairwells of
# LEVEL_ROW_STEP_PX and on 21 test stairwells (make_scene(3..11, "stairs_down") under the
# three sensor models): a lowest tread showed at most 2.0 x the median (46 flights), the
# landings seen deep (0.28-0.46 m) 4.5-11 x (7); landings that range or the far wall cut
# to a 0.05-0.06 m strip count as a tread.
LANDING_DEPTH = 3.0
# ... or when it holds this many times the median tread's points: the lower floor beyond a
# stairwell whose treads are one row each (descent_mask's flights, Kinect v2), seen through
# a strip of the far wall only 0.13 m deep but 704 points against the treads' 61-184
# (rendered room 940058; in 920058, 940004 and 940040 the landing is deep enough). Without
# it 940058's segment was 71 % lower floor and off the flight; with it the flights and
# scores of the rendered rooms 910000, 920000 and 940000-980000 (60 each) found by the
# level test are unchanged.
LANDING_POINTS = 3.0


@dataclass(frozen=True)
class Footprint:
    """A flight's top view: ``along`` its run (unit vector ``u`` in x, z) and ``across`` it."""

    u: tuple[float, float]
    along: tuple[float, float]
    across: tuple[float, float]

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Bool over points (..., 3): their top view lies inside the footprint (NaN: outside)."""
        u = np.asarray(self.u)
        a = points[..., 0] * u[0] + points[..., 2] * u[1]
        c = points[..., 2] * u[0] - points[..., 0] * u[1]
        with np.errstate(invalid="ignore"):
            return (a >= self.along[0]) & (a <= self.along[1]) & (c >= self.across[0]) & (c <= self.across[1])


def run_direction(xz: np.ndarray) -> np.ndarray:
    """Unit (x, z) along a flight's run from one tread's top-view points ``xz`` (N, 2): across
    the tread's long side (its first principal axis), pointing away from the camera. Not
    from tread centre to tread centre: a tread the view cuts at one end (a side wall's
    shadow, the image's edge) moves its centre sideways, and a side wall then falls inside
    the footprint (rendered room 940016, Kinect v1: half the stairs segment on the wall).
    A tread seen about as deep as wide gives no axis: then straight away from the camera."""
    c = xz.mean(axis=0)
    away = c / max(float(np.linalg.norm(c)), 1e-9)
    if len(xz) < 3:
        return away
    w, v = np.linalg.eigh(np.cov((xz - c).T))
    if w[1] < 4 * w[0]:  # the long side under twice the short one
        return away
    u = np.array([-v[1, 1], v[0, 1]])
    return u if u @ away >= 0 else -u


def _tread_core(xz: np.ndarray) -> np.ndarray:
    """A tread's top-view points without the strays at its height (a wall's or a flying
    point metres off: 2-5 % of the band on the RealSense stairwell of rendered room 920010,
    enough to turn its principal axis): those within half a run (RUN_M[1] / 2) of the
    points' median distance from the camera. A tread is seen at most a run deep."""
    d = np.hypot(xz[:, 0], xz[:, 1])
    keep = np.abs(d - np.median(d)) <= RUN_M[1] / 2
    return xz[keep] if keep.sum() >= 3 else xz


def _along_across(xz: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return xz @ u, xz @ np.array([-u[1], u[0]])


def flight_footprint(points: np.ndarray, treads: Treads, wall_m: float = 0.0) -> Footprint:
    """The top view of a stairwell's treads in ``points`` (N, 3; the level points it was found in).

    Along the run it starts at the top tread's near edge and ends at the far edge of the
    lowest tread seen (seen from above, a tread shows its far part: the nose above hides the
    rest), or at the near edge of the lowest level when that is a landing or the lower floor
    (LANDING_DEPTH), not one more tread. The pit's far wall and the lower floor stand beyond:
    taken into the segment they made 0.56-0.78 of it (rendered rooms 920052 and 950016,
    seeds as in LEVEL_ROW_STEP_PX) and 0.67 of it (a test stairwell, make_scene(11,
    "stairs_down") under Kinect v1), and the flight's segment was not on the flight.
    Percentiles (2-98), not extremes: a few wall or flying points at a tread's height lie
    metres off. ``wall_m`` is kept off either side (the side walls stand at the treads' ends).
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    levels = sorted(treads.levels_m, reverse=True)  # top tread first
    on = [pts[np.abs(pts[:, 1] - v) <= LEVEL_BAND_M][:, [0, 2]] for v in levels]
    on = [_tread_core(xz) for xz in on if len(xz)]
    u = run_direction(on[0])  # the top tread: the one best seen (the bottom one is often a landing)
    along = [_along_across(xz, u)[0] for xz in on]
    lo = min(float(np.percentile(a, 2)) for a in along)
    seen = [float(np.percentile(a, 90) - np.percentile(a, 10)) for a in along]
    counts = [len(xz) for xz in on]
    landing = len(along) > 1 and (
        seen[-1] > LANDING_DEPTH * float(np.median(seen[:-1]))
        or counts[-1] > LANDING_POINTS * float(np.median(counts[:-1]))
    )
    if landing:
        hi = float(np.percentile(along[-1], 2))  # the landing starts where the flight ends
    else:
        hi = float(np.percentile(along[-1], 98))
    hi = max(hi, max(float(np.percentile(a, 98)) for a in along[:-1]) if len(along) > 1 else hi)
    across = _along_across(np.concatenate(on), u)[1]
    c0, c1 = float(np.percentile(across, 2)), float(np.percentile(across, 98))
    if c1 - c0 > 4 * wall_m:
        c0, c1 = c0 + wall_m, c1 - wall_m
    return Footprint((float(u[0]), float(u[1])), (lo, hi), (c0, c1))

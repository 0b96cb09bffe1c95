"""Stairs going down seen by each sensor model (#11): the stairwell's treads are found among its
pit's walls, its segment lies on the flight (not on the far wall or the landing), and a flight
up keeps its treads past its handrails."""

from __future__ import annotations

import numpy as np
import pytest

from semsynth.learning import shapes
from semsynth.perception.camera import Camera, Pose
from semsynth.perception.stairs import (
    Treads,
    descent_mask,
    even_flight,
    fill_rows,
    find_treads,
    level_mask,
    smooth_rows,
)
from semsynth.pipeline import Pipeline
from semsynth.sim import SENSORS, PlacedMesh, SceneSpec, make_scene, render
from semsynth.sim import primitives as prim

SENSOR_NAMES = ("kinect1", "kinect2", "realsense_d435")


def _stairwell(seed: int, sensor: str):
    spec = make_scene(seed, kind="stairs_down", n_objects=0)
    cam = Camera.preset(sensor)
    return spec, cam, render(spec, cam, spec.pose, noise=True, seed=seed, sensor=SENSORS[sensor]())


# Measured (make_scene(3 and 5, "stairs_down"), the scene's own pose): the share of the
# treads' pixels level_mask calls level 0.92 / 0.86 (Kinect v1), 0.82 / 0.72 (Kinect v2),
# 0.69 / 0.56 (RealSense), of the pit walls' 0.05 / 0.06, 0.06 / 0.04, 0.20 / 0.28. Before
# the row test and the row smoothing the walls gave 0.43 / 0.40, 0.04 / 0.03, 0.57 / 0.54.
WALLS_LEVEL_AT_MOST = {"kinect1": 0.15, "kinect2": 0.15, "realsense_d435": 0.40}


@pytest.mark.parametrize("sensor", SENSOR_NAMES)
@pytest.mark.parametrize("seed", [3, 5])
def test_pit_walls_are_not_level_treads_are(seed, sensor):
    spec, cam, frame = _stairwell(seed, sensor)
    pts = spec.pose.to_ground(cam.backproject(frame.depth))
    exact = spec.pose.to_ground(cam.backproject(frame.depth_exact))
    seen = np.isfinite(pts[..., 1]) & frame.hole_mask
    bottom = np.nanmin(np.where(frame.hole_mask, exact[..., 1], np.nan))
    treads = seen & (frame.instance >= 0)
    walls = seen & (frame.instance < 0) & (np.abs(exact[..., 1] - bottom) > 0.02)  # not the pit's floor
    level = level_mask(pts)
    assert (level & treads).sum() / treads.sum() >= 0.45
    assert (level & walls).sum() / walls.sum() <= WALLS_LEVEL_AT_MOST[sensor]


# Measured on make_scene(3 and 5, "stairs_down"): treads 6 / 6 (Kinect v1), 6 / 5 (Kinect
# v2), 4 / 4 (RealSense), every pixel of the segment on the flight (1.00).
@pytest.mark.parametrize("sensor", SENSOR_NAMES)
@pytest.mark.parametrize("seed", [3, 5])
def test_a_stairwell_is_one_stairs_down_segment_on_its_flight(seed, sensor):
    spec, cam, frame = _stairwell(seed, sensor)
    pipe = Pipeline(camera=cam, classifier=None)
    res = pipe.run(frame.depth)
    down = [s for s in res.scene["segments"] if s["label"] == "stairs_down"]
    assert len(down) == 1 and down[0]["treads"] >= 3
    flight = next(o.index for o in frame.objects if o.kind == "stairs_down")
    inst = frame.instance[:: pipe.step, :: pipe.step]
    assert (inst[res.segmentation.labels == down[0]["id"]] == flight).mean() >= 0.9


def test_the_landing_and_far_wall_stay_out_of_the_stairwell():
    """make_scene(11, "stairs_down") under Kinect v1 sees four levels, the lowest its landing
    (0.34 m of it, its treads 0.03-0.04 m): the segment holds 0.95 flight (0.33 when it
    reached a run past the landing's near edge)."""
    spec, cam, frame = _stairwell(11, "kinect1")
    res = Pipeline(camera=cam, classifier=None).run(frame.depth)
    down = [s for s in res.scene["segments"] if s["label"] == "stairs_down"]
    assert len(down) == 1
    flight = next(o.index for o in frame.objects if o.kind == "stairs_down")
    assert (frame.instance[res.segmentation.labels == down[0]["id"]] == flight).mean() >= 0.8


def test_row_smoothing_leaves_flying_pixels_out():
    """A tread's row at y = -0.36 m with every third pixel a flying one (mixed with the tread
    below, 0.08 m lower) keeps its height; a pixel without a reading stays without one."""
    row = np.zeros((1, 30, 3), dtype=np.float32)
    row[0, :, 0] = np.linspace(-0.5, 0.5, 30)
    row[0, :, 1] = -0.36
    row[0, :, 2] = 2.0
    row[0, ::3, 1] = -0.44
    row[0, 7] = np.nan
    out = smooth_rows(row, 9)
    tread = np.ones(30, dtype=bool)
    tread[::3] = False
    tread[7] = False
    np.testing.assert_allclose(out[0, tread, 1], -0.36, atol=1e-6)
    np.testing.assert_allclose(out[0, ::3, 1], -0.44, atol=1e-6)
    assert np.isnan(out[0, 7]).all()


def _smooth_rows_brute(points: np.ndarray, width: int, band: float = 0.05) -> np.ndarray:
    """smooth_rows by its definition, one pixel at a time: the mean of the points within
    width // 2 columns in its row whose height lies within ``band`` of its own (itself
    included), NaN where the point has no reading (any coordinate not finite)."""
    h, w, _ = points.shape
    pts = points.astype(np.float64)
    out = np.full((h, w, 3), np.nan)
    r = width // 2
    for i in range(h):
        for j in range(w):
            if not np.isfinite(pts[i, j]).all():
                continue
            near = [pts[i, c] for c in range(max(0, j - r), min(w, j + r + 1))
                    if np.isfinite(pts[i, c]).all() and abs(pts[i, c, 1] - pts[i, j, 1]) <= band]
            out[i, j] = np.mean(near, axis=0)
    return out


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_smooth_rows_is_the_banded_row_mean(dtype):
    """smooth_rows against its definition computed pixel by pixel: a noisy strided box of a
    cloud with missing readings (a NaN in any one coordinate), flying pixels (inf) and a
    row narrower than the smoothing width."""
    rng = np.random.default_rng(7)
    cloud = rng.normal(0.0, 0.4, (24, 30, 3)).astype(dtype)
    cloud[..., 1] = np.round(cloud[..., 1] * 4) / 4 + rng.normal(0, 0.02, (24, 30))
    for c in range(3):
        cloud[..., c][rng.random((24, 30)) < 0.05] = np.nan
    cloud[rng.random((24, 30)) < 0.02, 1] = np.inf
    for box in (cloud[5:20, 3:27], cloud[:, :3], cloud):
        for width in (9, 5, 1):
            got, want = smooth_rows(box, width), _smooth_rows_brute(box, width)
            assert got.dtype == np.float32 and got.shape == want.shape
            np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
            np.testing.assert_allclose(got, want, atol=2e-6, equal_nan=True)
            assert np.isfinite(got).any()


@pytest.mark.parametrize("seed", [3, 6, 9])
def test_a_flight_with_handrails_has_its_treads(seed):
    """A straight open flight with handrails both sides (the style rendered room 950044's
    flight had) seen from 1.16 m, 15.9 degrees down: the rails at each tread's height lie
    over the treads below it and pull its near edge back; the treads' median distance still
    moves on a run a tread. (Of the shapes' seeds 0-15, 3 and 6 were refused by near edges
    and centres alone.)"""
    mesh = shapes.generate("stairs", np.random.default_rng(seed), "straight/open/both")
    lo, hi = mesh.bounds
    mesh.apply_translation((-(lo[0] + hi[0]) / 2.0, 0.0, 2.0 - lo[2]))
    cam = Camera.preset("kinect1")
    scene = SceneSpec(objects=[PlacedMesh(mesh, "stairs_up")], floor=prim.floor_with_hole((-10, 10, -2, 12), None))
    frame = render(scene, cam, Pose(1.16, 15.9, 0.0), noise=True, seed=seed)
    pts = frame.pose.to_ground(cam.backproject(frame.depth))
    t = find_treads(pts[(frame.instance == 0) & np.isfinite(pts[..., 1])])
    assert t.flight and t.direction == "up", t.why


@pytest.mark.parametrize("first,second,flight", [(0.07, 0.18, False), (0.15, 0.30, True)])
def test_a_first_step_lower_than_any_riser_is_no_flight(first, second, flight):
    """Two level boards one run apart: 0.07 and 0.18 m up (a bookshelf's plinth and bottom
    shelf made rendered room 970000's phantom flight) is no flight, a first riser of 0.07 m
    being under any code's least (102 mm); 0.15 and 0.30 m is one."""
    import trimesh

    mesh = trimesh.util.concatenate([prim.box_between((-0.5, 0.0, 2.0), (0.5, first, 2.6)),
                                     prim.box_between((-0.5, 0.0, 2.3), (0.5, second, 2.6))])
    cam = Camera.preset("kinect1")
    scene = SceneSpec(objects=[PlacedMesh(mesh, "stairs_up")], floor=prim.floor_with_hole((-10, 10, -2, 12), None))
    frame = render(scene, cam, Pose(1.2, 15.0, 0.0), noise=True, seed=1)
    pts = frame.pose.to_ground(cam.backproject(frame.depth))
    t = find_treads(pts[(frame.instance == 0) & np.isfinite(pts[..., 1])])
    assert t.flight == flight, t.why


def test_fill_rows_takes_the_nearest_reading_in_the_row():
    row = np.full((1, 12, 3), np.nan, dtype=np.float32)
    row[0, 2] = (0.0, -0.2, 2.0)
    row[0, 5] = (0.1, -0.4, 2.0)
    out = fill_rows(row, 2)
    assert out[0, 0, 1] == out[0, 1, 1] == out[0, 3, 1] == np.float32(-0.2)
    assert out[0, 4, 1] == out[0, 6, 1] == out[0, 7, 1] == np.float32(-0.4)  # 4: nearer to 5
    assert np.isnan(out[0, 8:]).all()  # more than 2 columns from any reading
    np.testing.assert_array_equal(out[0, [2, 5]], row[0, [2, 5]])


@pytest.mark.parametrize("sensor", SENSOR_NAMES)
@pytest.mark.parametrize("seed", [3, 5])
def test_a_stairwell_cut_by_missing_readings_is_one_flight(seed, sensor):
    """A band of 16 columns without a reading down the middle of the flight (as a stereo
    sensor's blotch cut rendered room 980028's) leaves two patches, each too narrow for a
    stairwell: found only when the patches connect through the missing readings."""
    spec, cam, frame = _stairwell(seed, sensor)
    flight = next(o.index for o in frame.objects if o.kind == "stairs_down")
    cols = np.flatnonzero((frame.instance == flight).any(axis=0))
    c = (int(cols.min()) + int(cols.max())) // 2
    depth = frame.depth.copy()
    depth[:, c - 8 : c + 8] = np.nan
    res = Pipeline(camera=cam, classifier=None).run(depth)
    down = [s for s in res.scene["segments"] if s["label"] == "stairs_down"]
    assert len(down) == 1
    assert (frame.instance[res.segmentation.labels == down[0]["id"]] == flight).mean() >= 0.9


@pytest.mark.parametrize("seed", [3, 5])
def test_a_dark_stairwell_under_stereo_is_found(seed):
    """Every object dark under the RealSense model (70 % of its pixels lost, as the flights of
    rendered rooms 910028 and 940046): 21 % of the flight keeps a reading, in specks too small
    for a patch. Of make_scene(3..14, "stairs_down") so rendered, 7 of 12 found (none before
    the bridged pass)."""
    from semsynth.sim.noise import RealSenseNoise

    spec = make_scene(seed, kind="stairs_down", n_objects=0)
    cam = Camera.preset("realsense_d435")
    frame = render(spec, cam, spec.pose, noise=True, seed=seed, sensor=RealSenseNoise(dark_object_fraction=1.0))
    flight = next(o.index for o in frame.objects if o.kind == "stairs_down")
    res = Pipeline(camera=cam, classifier=None).run(frame.depth)
    down = [s for s in res.scene["segments"] if s["label"] == "stairs_down"]
    assert len(down) == 1
    assert (frame.instance[res.segmentation.labels == down[0]["id"]] == flight).mean() >= 0.9


def test_a_stairwell_whose_deepest_tread_is_nearer_is_no_flight():
    """Two level boards below the floor, one riser apart and one run apart: a stairwell when
    the deeper lies farther (seen from its top), none when the deeper lies nearer (a shallow
    pit's floor with a heap of its far wall's noisy pixels one riser above it, pit rooms
    961033 and 981057)."""
    rng = np.random.default_rng(0)

    def board(y: float, z0: float) -> np.ndarray:
        x = rng.uniform(-0.5, 0.5, 600)
        z = rng.uniform(z0, z0 + 0.28, 600)
        return np.stack([x, np.full(600, y), z], axis=1)

    down = np.concatenate([board(-0.17, 2.0), board(-0.34, 2.3)])
    assert find_treads(down, below_floor=True).flight
    pit = np.concatenate([board(-0.17, 2.3), board(-0.34, 2.0)])
    t = find_treads(pit, below_floor=True)
    assert not t.flight and "nearer" in t.why


def test_a_stairwell_of_thin_strips_is_found_with_the_one_row_step():
    """Rendered room 970016 (benchmarks/real_frames.py's rendered_room, Kinect v1, 1.77 m off
    the flight's edge, 1.25 m up): its treads show 2.8, 2.2, 1.8 ... rows each, so the pixel
    two rows off lies on the next tread; the one-row step finds it (two treads)."""
    from semsynth.sim import render_worn

    seed = 970016
    spec = make_scene(seed, kind="stairs_down", furniture=True, styles="held_out")
    cam, frame = render_worn(spec, "kinect1", seed)
    res = Pipeline(camera=cam, classifier=None).run(frame.depth)
    down = [s for s in res.scene["segments"] if s["label"] == "stairs_down"]
    assert len(down) == 1
    flight = next(o.index for o in frame.objects if o.kind == "stairs_down")
    assert (frame.instance[res.segmentation.labels == down[0]["id"]] == flight).mean() >= 0.5


def _column_cloud(heights: list[float], depth: list[float], width: int = 4) -> np.ndarray:
    """An organised cloud (rows, width, 3) whose every column holds these heights and
    distances, the nearest (first) in the bottom row."""
    rows = len(heights)
    pts = np.zeros((rows, width, 3), dtype=np.float32)
    pts[..., 0] = np.linspace(-0.3, 0.3, width)
    pts[::-1, :, 1] = np.asarray(heights, dtype=np.float32)[:, None]
    pts[::-1, :, 2] = np.asarray(depth, dtype=np.float32)[:, None]
    return pts


def test_the_walk_down_keeps_one_row_treads_and_stops_at_the_far_wall():
    """Treads one row each (Kinect v2 at 2-3 m, rendered room 940040), then the lower floor
    eight rows deep, then the far wall rising: the walk keeps the treads, three rows of the
    floor (DESCENT_CAP_ROWS) and nothing of the wall; an object in the hole stops a column."""
    heights = [-0.19, -0.38, -0.57] + [-0.76] * 8 + [-0.70, -0.60, -0.50]
    depth = [2.1, 2.4, 2.7] + list(np.linspace(3.0, 3.5, 8)) + [3.8] * 3
    pts = _column_cloud(heights, depth)
    within = np.ones(pts.shape[:2], dtype=bool)
    kept = descent_mask(pts, within)
    rows = pts.shape[0]
    assert kept[rows - 3 :].all()  # the three treads (the bottom rows)
    assert kept[rows - 11 : rows - 3].sum(axis=0).tolist() == [3] * 4  # the floor, capped
    assert not kept[: rows - 11].any()  # the far wall
    within[rows - 2, 0] = False  # a reading outside the hole, one row in: column 0 stops there
    kept = descent_mask(pts, within)
    assert kept[:, 0].sum() == 1 and kept[rows - 1, 0]


def test_a_walked_flight_needs_three_treads_at_even_runs():
    """A pit's near edge gives a "tread" of mixed pixels over the pit's floor: two levels
    (pit rooms 910546, 940546, 980533), or three at uneven runs (940559). A flight found by
    the walk must show three treads or more, their runs within RISER_SPREAD of each other."""
    even = Treads((-0.54, -0.36, -0.18), ((0.0, 2.7), (0.0, 2.4), (0.0, 2.1)), flight=True, why="flight")
    assert even_flight(even)
    two = Treads((-0.31, -0.13), ((-0.3, 3.1), (-0.5, 2.6)), flight=True, why="flight")
    assert not even_flight(two)
    uneven = Treads((-0.42, -0.29, -0.14), ((0.01, 2.3), (-0.06, 2.13), (-0.4, 1.7)), flight=True, why="flight")
    assert not even_flight(uneven)
    assert not even_flight(Treads((-0.54, -0.36, -0.18), even.centres_m, flight=False, why="no"))


def test_a_stairwell_of_one_row_treads_under_kinect2_is_found():
    """Rendered room 940040 (benchmarks/real_frames.py's rendered_room, Kinect v2): treads one
    row each, which no level test keeps; the walk down finds the flight, its segment on it."""
    from semsynth.sim import render_worn

    seed = 940040
    spec = make_scene(seed, kind="stairs_down", furniture=True, styles="held_out")
    cam, frame = render_worn(spec, "kinect2", seed)
    res = Pipeline(camera=cam, classifier=None).run(frame.depth)
    down = [s for s in res.scene["segments"] if s["label"] == "stairs_down"]
    assert len(down) == 1 and down[0]["treads"] >= 3
    flight = next(o.index for o in frame.objects if o.kind == "stairs_down")
    assert (frame.instance[res.segmentation.labels == down[0]["id"]] == flight).mean() >= 0.5


@pytest.mark.parametrize("seed", [910546, 940559])
def test_a_pit_walked_down_is_no_stairwell(seed):
    """Pit rooms 910546 (Kinect v2) and 940559 (RealSense; benchmarks/ground_rooms.py's
    pit_room): the walk down their holes found a "flight" before even_flight."""
    from semsynth.sim import render_worn

    spec = make_scene(seed, kind="hole")
    cam, frame = render_worn(spec, "kinect2" if seed == 910546 else "realsense_d435", seed)
    res = Pipeline(camera=cam, classifier=None).run(frame.depth)
    assert not [s for s in res.scene["segments"] if s["label"] in ("stairs_up", "stairs_down")]

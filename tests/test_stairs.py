"""Stairs first (#11): flights found by their treads, stairs going down, no phantom stairs,
label reasons and segments.png."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from semsynth.perception.camera import Camera, Pose
from semsynth.perception.stairs import find_treads, level_mask
from semsynth.pipeline import LABEL_REASONS, Pipeline
from semsynth.sim import PlacedMesh, SceneSpec, make_scene, render
from semsynth.sim import primitives as prim

CAM = Camera.preset("kinect1")


CHEST = Pose(1.2, 15.0, 0.0)  # the demo's chest-worn camera


def _seen(mesh, pose: Pose = CHEST, below: bool = False, noise: bool = True):
    """Ground-frame points of ``mesh`` as a Kinect v1 sees it standing on a floor (with a pit under it)."""
    lo, hi = mesh.bounds
    if below:
        hole = (lo[0], hi[0], lo[2], hi[2] + 0.5)
        floor = prim.floor_with_hole((-10, 10, -2, 12), hole) + prim.pit(hole, -lo[1])
    else:
        floor = prim.floor_with_hole((-10, 10, -2, 12), None)
    frame = render(SceneSpec(objects=[PlacedMesh(mesh, "stairs_down" if below else "stairs_up")], floor=floor),
                   CAM, pose, noise=noise, seed=1)
    pts = frame.pose.to_ground(CAM.backproject(frame.depth))
    sel = frame.instance == 0
    if below:  # what the pipeline hands find_treads: the level hole points
        sel = frame.hole_mask & level_mask(pts)
    return pts[sel & np.isfinite(pts[..., 1])]


@pytest.mark.parametrize("n,rise,tread,z", [(3, 0.15, 0.28, 2.0), (5, 0.19, 0.25, 1.6), (8, 0.17, 0.32, 2.4)])
def test_a_flight_up_has_treads(n, rise, tread, z):
    t = find_treads(_seen(prim.stairs_up(n, rise, tread, 1.0, 0.1, z)))
    assert t.flight and t.direction == "up", t.why
    assert t.riser_m == pytest.approx(rise, abs=0.02)


def test_a_flight_down_has_treads_below_the_floor():
    pts = _seen(prim.stairs_down(6, 0.17, 0.28, 1.0, 0.0, 1.3), pose=Pose(1.2, 30.0, 0.0), below=True)
    t = find_treads(pts, below_floor=True)
    assert t.flight and t.direction == "down", t.why


@pytest.mark.parametrize("what", ["wall", "shelves", "bed_with_pillow", "table", "armchair"])
def test_no_flight_in_furniture_and_walls(what):
    import trimesh

    if what == "wall":
        mesh = prim.box_between((-1.5, 0.0, 3.0), (1.5, 2.4, 3.1))
    elif what == "shelves":  # a bookcase: boards 0.3 m apart, stacked straight up
        mesh = trimesh.util.concatenate([prim.box_between((-0.4, h, 2.6), (0.4, h + 0.02, 2.9))
                                         for h in (0.0, 0.3, 0.6, 0.9, 1.2)])
    elif what == "bed_with_pillow":  # mattress at 0.55 m, a pillow 0.15 m higher at its head
        mesh = trimesh.util.concatenate([prim.box_between((-0.8, 0.0, 2.0), (0.8, 0.55, 4.0)),
                                         prim.box_between((-0.6, 0.55, 3.5), (0.6, 0.70, 3.9))])
    elif what == "armchair":  # seat 0.43, arms 0.63, back 0.81: three levels about a riser apart
        mesh = trimesh.util.concatenate([prim.box_between((-0.3, 0.0, 2.0), (0.3, 0.43, 2.5)),
                                         prim.box_between((-0.4, 0.0, 2.0), (-0.3, 0.63, 2.7)),
                                         prim.box_between((0.3, 0.0, 2.0), (0.4, 0.63, 2.7)),
                                         prim.box_between((-0.3, 0.0, 2.5), (0.3, 0.81, 2.7))])
    else:
        mesh = trimesh.util.concatenate([prim.box_between((-0.6, 0.7, 2.0), (0.6, 0.74, 2.8)),
                                         prim.box_between((-0.55, 0.0, 2.05), (-0.5, 0.7, 2.1))])
    assert not find_treads(_seen(mesh)).flight


@pytest.fixture(scope="module")
def stairs_down_frame():
    for seed in range(3, 40):
        spec = make_scene(seed, kind="stairs_down", n_objects=0)
        frame = render(spec, CAM, spec.pose, noise=True, seed=seed)
        inst = [o for o in frame.objects if o.kind == "stairs_down"]
        if inst and inst[0].n_valid > 3000:
            return frame
    pytest.fail("no stairs_down scene with the flight in view")  # pragma: no cover


def test_stairs_down_is_a_labelled_drop(stairs_down_frame, tmp_path):
    """The stairwell comes out as stairs_down (without any classifier), drawn as a hole with a label."""
    res = Pipeline(camera=CAM, classifier=None).run(stairs_down_frame.depth)
    down = [s for s in res.scene["segments"] if s["label"] == "stairs_down"]
    assert len(down) == 1 and down[0]["treads"] >= 2 and down[0]["centroid_m"][1] < 0
    # drawn: a label stamp at level 3 inside hole pins
    r, c = down[0]["pin"]
    assert res.pins[r - 2: r + 3, c - 2: c + 3].max() >= 3
    assert (res.pins == 0).sum() > 0


def test_no_stairs_in_rooms_without_stairs():
    pipe = Pipeline(camera=CAM)
    for seed in (5, 6, 7):
        spec = make_scene(seed, kind="furniture", styles="held_out")
        res = pipe.run(render(spec, CAM, spec.pose, seed=seed).depth)
        assert not [s for s in res.scene["segments"] if s["label"] in ("stairs_up", "stairs_down")]


def test_every_unlabelled_segment_says_why(real_depth_path, tmp_path):
    from semsynth.io.outputs import write_outputs

    for classifier in ("default", None):
        res = Pipeline(camera=CAM, classifier=classifier).run(real_depth_path)
        for s in res.scene["segments"]:
            if s["label"] is None:
                assert s["label_reason"] in LABEL_REASONS
            else:
                assert s["label_reason"] is None
            if classifier is None:
                assert s["label_reason"] == "no_classifier" and s["raw_label"] is None
            elif s["label_reason"] == "wall" or s["label"] == "stairs_down" and s["treads"]:
                # walls and stairwells are not classified (Pipeline._classify)
                assert s["raw_label"] is None and s["prob"] is None
            else:
                assert s["raw_label"] is not None and 0 <= s["prob"] <= 1
    files = write_outputs(res, tmp_path)
    seg = cv2.imread(files["segments.png"], cv2.IMREAD_UNCHANGED)
    assert seg.dtype == np.uint16 and seg.shape == res.depth.shape
    ids = {s["id"] for s in json.loads(open(files["scene.json"]).read())["segments"]}
    assert set(np.unique(seg[seg > 0]) - 1) == ids
    k = next(iter(ids))
    np.testing.assert_array_equal(seg == k + 1, res.segmentation.labels == k)


def test_the_staircase_frame_is_stairs_up():
    """The real Kinect v2 stair frame: its flight is labelled stairs_up (treads found, not hidden)."""
    from tests.conftest import SHARED

    folder = SHARED / "data" / "real" / "kv2_stairs_0000"
    if not folder.exists():
        pytest.skip("../shared/data/real not present")
    res = Pipeline(camera=Camera.from_yaml(folder / "camera.yaml")).run(folder / "depth.png")
    labels = [s["label"] for s in res.scene["segments"]]
    assert "stairs_up" in labels and "stairs_down" not in labels


def test_no_phantom_stairs_on_the_real_frames_without_stairs():
    from tests.conftest import SHARED

    root = SHARED / "data" / "real"
    if not root.exists():
        pytest.skip("../shared/data/real not present")
    for folder in sorted(p for p in root.iterdir() if (p / "frame.json").exists()):
        info = json.loads((folder / "frame.json").read_text())
        if info["has_stairs"]:
            continue
        res = Pipeline(camera=Camera.from_yaml(folder / "camera.yaml")).run(folder / "depth.png")
        assert not [s for s in res.scene["segments"] if s["label"] in ("stairs_up", "stairs_down")], folder.name


def test_a_single_step_is_a_first_step_not_a_flight():
    """What keeps a sure network 'stairs' when noise blurs the treads above: a level surface one
    riser up. A wall has none."""
    one = find_treads(_seen(prim.stairs_up(1, 0.17, 0.30, 1.0, 0.0, 2.0)))
    assert one.first_step and not one.flight
    assert not find_treads(_seen(prim.box_between((-1.5, 0.0, 3.0), (1.5, 2.4, 3.1)))).first_step


@pytest.mark.parametrize("sensor", ["kinect2", "realsense_d435"])
def test_stairwells_seen_from_their_top_with_tof_and_stereo_noise(sensor):
    """A stairwell seen from its top shows each tread as a strip a few rows tall (the nose
    above hides the rest): the level test must pass them from one side. Rendered stairwells
    (seeds outside the benchmark's sets) that the two-sided test lost with these sensors."""
    from semsynth.sim import SENSORS

    cam = Camera.preset(sensor)
    pipe = Pipeline(camera=cam, classifier=None)
    found = 0
    for seed in (600, 601, 602, 605):
        spec = make_scene(seed, kind="stairs_down", n_objects=0)
        frame = render(spec, cam, spec.pose, noise=True, seed=seed, sensor=SENSORS[sensor]())
        segs = pipe.run(frame.depth).scene["segments"]
        found += any(s["label"] == "stairs_down" and s["treads"] >= 2 for s in segs)
    assert found >= 3  # measured: 4 of 4 with either sensor (the two-sided test: 2 and 0 of 4)


def test_a_narrow_pit_with_two_levels_is_no_stairwell():
    """Two level patches below the floor, a riser apart but 0.4 m wide (a floor taken at a
    bed's top sees such "treads" beside a night stand): no stairwell is that narrow."""
    mesh = prim.stairs_down(6, 0.17, 0.28, 0.4, 0.0, 1.3)
    t = find_treads(_seen(mesh, pose=Pose(1.2, 30.0, 0.0), below=True), below_floor=True)
    assert not t.flight and "wide" in t.why
    wide = find_treads(_seen(prim.stairs_down(6, 0.17, 0.28, 1.0, 0.0, 1.3), pose=Pose(1.2, 30.0, 0.0), below=True),
                       below_floor=True)
    assert wide.flight


def _tread_levels_every_bin(y: np.ndarray) -> list[float]:
    """stairs.tread_levels as it was (847d0e9): the ring's median and the largest window
    near it made at every bin, then the hits picked."""
    from semsynth.perception import stairs as st

    y = np.asarray(y, dtype=np.float64)
    y = y[np.isfinite(y)]
    if len(y) < 2 * st.MIN_TREAD_POINTS:
        return []
    lo = float(y.min()) - st.RING_BINS[1] * st.BIN_M
    nb = int(np.ceil((float(y.max()) - lo) / st.BIN_M)) + st.RING_BINS[1] + 1
    need = max(st.MIN_TREAD_POINTS, st.MIN_TREAD_SHARE * len(y))
    r1, hw = st.RING_BINS[1], st.HALF_WINDOW_BINS
    padded = np.zeros(nb + 2 * r1)
    padded[r1 : r1 + nb] = np.bincount(((y - lo) / st.BIN_M).astype(np.int64), minlength=nb)
    csum = np.concatenate([[0.0], np.cumsum(padded)])
    window = csum[r1 + hw + 1 : r1 + hw + 1 + nb] - csum[r1 - hw : r1 - hw + nb]
    if not (window >= need).any():
        return []
    ring = np.sort(padded[np.arange(nb)[:, None] + st._RING], axis=1)
    m = st._RING.size
    background = (ring[:, (m - 1) // 2] + ring[:, m // 2]) / 2 * (2 * hw + 1)
    wp = np.concatenate([np.zeros(4), window, np.zeros(4)])
    peak_max = wp[np.arange(nb)[:, None] + np.arange(9)].max(axis=1)
    hits = np.flatnonzero((window >= need) & (window >= st.PEAK_GAIN * np.maximum(background, 1.0))
                          & (window >= peak_max))
    levels = sorted(float(y[np.abs(y - (lo + (i + 0.5) * st.BIN_M)) <= st.LEVEL_BAND_M].mean()) for i in hits)
    merged: list[float] = []
    for v in levels:
        if not (merged and v - merged[-1] < st.RISER_M[0] / 2):
            merged.append(v)
    return merged


def test_tread_levels_at_candidate_bins_are_those_of_every_bin():
    """The speed form (ring and peak made only where a window holds a tread's points) finds
    the same levels, float for float, on clouds with and without heaps, NaNs and float32."""
    from semsynth.perception.stairs import tread_levels

    rng = np.random.default_rng(8)
    found = 0
    for trial in range(400):
        n = int(rng.integers(20, 9000))
        parts = [rng.uniform(-0.5, rng.uniform(0.2, 2.5), n)]
        for _ in range(int(rng.integers(0, 5))):
            parts.append(rng.normal(rng.uniform(-0.3, 1.5), rng.uniform(0.002, 0.03), int(rng.integers(10, n + 11))))
        y = np.concatenate(parts)
        if trial % 5 == 0:
            y[rng.integers(0, len(y), 3)] = np.nan
        if trial % 2:
            y = y.astype(np.float32)
        want = _tread_levels_every_bin(y)
        assert tread_levels(y) == want
        found += len(want) >= 2
    assert found > 50  # the heaps made treads, not only empty answers


def test_find_treads_many_is_find_treads_of_each():
    """The clouds' histograms made in one pass (find_treads_many, as the classification asks)
    give each cloud find_treads' own answer: flights, one-step clouds, walls, heaps of noise,
    clouds too small to look at, with NaN rows and beyond MAX_POINTS."""
    from semsynth.perception.stairs import MAX_POINTS, find_treads_many

    rng = np.random.default_rng(12)
    clouds = [
        _seen(prim.stairs_up(4, 0.17, 0.28, 1.0, 0.1, 2.0)),
        _seen(prim.stairs_up(1, 0.17, 0.30, 1.0, 0.0, 2.0)),
        _seen(prim.box_between((-1.5, 0.0, 3.0), (1.5, 2.4, 3.1))),
        rng.normal(size=(30, 3)).astype(np.float32),
        np.zeros((0, 3), dtype=np.float32),
    ]
    for _ in range(40):
        n = int(rng.integers(50, 2 * MAX_POINTS))
        pts = rng.uniform(-1.0, 1.0, (n, 3)).astype(np.float32)
        for _ in range(int(rng.integers(0, 4))):  # level heaps one riser or so apart
            k = int(rng.integers(0, n))
            pts[:k, 1] = rng.normal(rng.uniform(0.0, 1.2), 0.01, k)
        if rng.random() < 0.2:
            pts[rng.integers(0, n, 5), int(rng.integers(0, 3))] = np.nan
        clouds.append(pts[rng.permutation(n)])
    assert sum(find_treads(c).flight for c in clouds) >= 1
    assert find_treads_many(clouds) == [find_treads(c) for c in clouds]
    assert find_treads_many([]) == []


def test_a_flight_up_whose_risers_bury_its_treads_is_found_among_its_level_pixels():
    """Rendered room 950038 (benchmarks/real_frames.py's rendered_room, RealSense, 2.7-3.9 m):
    the network is sure of stairs (p = 1.00) but the stereo noise spreads the risers' pixels
    over the treads' heights, so the segment's points show no flight; its level pixels do
    (Pipeline._classify's retry, _level_treads)."""
    from semsynth.sim import make_scene, render_worn

    seed = 950038
    spec = make_scene(seed, kind="stairs_up", furniture=True, styles="held_out")
    cam, frame = render_worn(spec, "realsense_d435", seed)
    res = Pipeline(camera=cam).run(frame.depth)
    up = [s for s in res.scene["segments"] if s["label"] == "stairs_up"]
    assert len(up) == 1 and up[0]["treads"] >= 3
    flight = next(o.index for o in frame.objects if o.kind == "stairs_up")
    assert (frame.instance[res.segmentation.labels == up[0]["id"]] == flight).mean() >= 0.9


@pytest.mark.parametrize("room, treads, prob", [
    ((14, 1_140_000), 4, 0.99), ((2, 1_110_000), 4, 0.99), ((2, 970_000), 2, 0.99), ((50, 1_150_000), 2, 0.85)])
def test_a_flight_whose_first_step_is_another_piece_is_one_flight(room, treads, prob):
    """Rendered rooms 1140014 (Kinect v2, open risers) and 1110002 (RealSense, behind a
    toilet): the flight's first tread lies in one piece (with the stringers' feet), the
    treads above it in another, which the network calls stairs at p >= 0.99 but whose
    nearest tread is 2.3-2.5 risers off the floor; 970002 (RealSense, dark treads): one
    tread, 0.44 m up, in the stairs piece, the first (0.26 m) in a piece beside it. Alone
    neither is a flight, together they are (Pipeline._flights_in_pieces), one segment
    labelled stairs_up on the flight, the stairs piece's prediction kept; without the merge
    both pieces are stairs_up. 1150050 (Kinect v2, a turning flight): the first treads are
    a flight already (p = 0.90), the upper run beside it, the flight's largest piece, is
    stairs at p = 0.78 only: its level pixels are read because the flight beside it is
    drawn, and the joined flight keeps the surer prediction."""
    from conftest import benchmark_module

    _, _, cam, frame, _ = benchmark_module("real_frames").rendered_room(*room)
    k = next(o.index for o in frame.objects if o.kind == "stairs_up")
    for merge in (True, False):
        res = Pipeline(camera=cam, merge=merge).run(frame.depth)
        on = [s for s in res.scene["segments"]
              if (frame.instance[res.segmentation.labels == s["id"]] == k).mean() > 0.5]
        up = [s for s in on if s["label"] == "stairs_up"]
        largest = max(on, key=lambda s: s["n_points"])
        assert largest["label"] == "stairs_up" and largest["treads"] >= treads
        if merge:
            assert len(up) == 1 and up[0]["raw_label"] == "stairs" and up[0]["prob"] >= prob
        else:
            assert len(up) >= 2


def test_an_unsure_stairs_answer_is_not_looked_at_among_its_level_pixels(real_depth_path, monkeypatch):
    """The level pixels of a segment (pipeline._level_treads, a pass over its box) are read
    only where the network is sure of stairs: on the real Kinect chair frame the wall and
    curtain behind the chair (segment 0, 1.67 m tall, 2.5 m off), stairs at p = 0.79 with pieces beside it, took three such passes (55 ms a frame) as the
    upper part of a flight in pieces, and made none."""
    import semsynth.pipeline as pipeline_mod

    calls: list[object] = []
    real = pipeline_mod._level_treads

    def counted(points_g, seg_labels, seg_id):
        calls.append(seg_id)
        return real(points_g, seg_labels, seg_id)

    monkeypatch.setattr(pipeline_mod, "_level_treads", counted)
    res = Pipeline(camera=CAM).run(real_depth_path)
    unsure = [lab for lab in res.labels if lab.prediction is not None and lab.prediction.label.value == "stairs"
              and lab.prediction.prob < 0.85]
    assert unsure  # the frame holds such a segment, or the test would prove nothing
    assert calls == [] and not any(lab.label is not None and "stairs" in lab.label.value for lab in res.labels)


def _room_without_stairs(i: int, seed0: int):
    """(camera, frame) of a rendered room that holds no stairs (asserted)."""
    from conftest import benchmark_module

    _, _, cam, frame, _ = benchmark_module("real_frames").rendered_room(i, seed0)
    assert not any(str(o.kind).startswith("stairs") for o in frame.objects)
    return cam, frame


def _stairs_labels(cam, frame) -> list[str]:
    res = Pipeline(camera=cam).run(frame.depth)
    return [s["label"] for s in res.scene["segments"] if s["label"] and s["label"].startswith("stairs")]


@pytest.mark.parametrize("room", [(39, 1_170_000), (11, 1_190_000), (25, 1_400_000)])
def test_treads_alone_do_not_make_stairs_where_the_network_all_but_rules_them_out(room, monkeypatch):
    """Rendered rooms 1170039 (a bench: its seat over its panel ends), 1190011 (a chair) and
    1400025 (a night stand, RealSense): find_treads makes a flight of two "treads", the
    network is unsure of its best class and gives stairs p <= 0.04. Without
    TREADS_MIN_STAIRS_P each frame, which has no stairs, shows a stairs label."""

    import semsynth.pipeline as pipeline_mod

    cam, frame = _room_without_stairs(*room)
    assert _stairs_labels(cam, frame) == []
    monkeypatch.setattr(pipeline_mod, "TREADS_MIN_STAIRS_P", 0.0)
    assert _stairs_labels(cam, frame) != []  # the frame holds such a "flight", or the test would prove nothing


def _stairs_on_flight(cam, frame, **kw) -> tuple[list[dict], list[dict]]:
    """(the segments mostly on the frame's flight, those of them labelled stairs_up)."""
    res = Pipeline(camera=cam, **kw).run(frame.depth)
    k = next(o.index for o in frame.objects if o.kind == "stairs_up")
    on = [s for s in res.scene["segments"]
          if (frame.instance[res.segmentation.labels == s["id"]] == k).mean() > 0.5]
    return on, [s for s in on if s["label"] == "stairs_up"]


@pytest.mark.parametrize("room", [(44, 1_420_000), (8, 1_170_000), (2, 1_420_000)])
def test_a_flight_behind_furniture_is_drawn_by_its_hidden_foot(room, monkeypatch):
    """Rendered rooms 1420044 (Kinect v1, a flight behind a chair), 1170008 (Kinect v1,
    behind a desk) and 1420002 (RealSense, behind a night stand): the network is sure of
    stairs (p >= 0.9997) but the furniture in front hides the first steps, so no flight
    and no first step is seen; the chair, desk or night stand lies under 0.83-1.00 of the
    flight's image columns (perception.occlusion). Without HIDDEN_FOOT_SHARE the flight
    goes undrawn (stairs_without_treads)."""
    from conftest import benchmark_module

    import semsynth.pipeline as pipeline_mod

    _, _, cam, frame, _ = benchmark_module("real_frames").rendered_room(*room)
    _, up = _stairs_on_flight(cam, frame)
    assert len(up) == 1 and up[0]["treads"] == 0 and up[0]["prob"] >= 0.95
    monkeypatch.setattr(pipeline_mod, "HIDDEN_FOOT_SHARE", 1.01)
    on, up = _stairs_on_flight(cam, frame)
    assert up == [] and "stairs_without_treads" in {s["label_reason"] for s in on}


def test_a_hidden_foot_alone_is_no_flight_where_the_network_is_less_sure(monkeypatch):
    """Rendered room 1170007 (RealSense, no stairs): a toilet seen behind a sofa, its foot
    hidden over 0.99 of its columns, which the network calls stairs at p = 0.886. Under
    HIDDEN_FOOT_MIN_P it is no flight; at the threshold (0.85) it would be one."""

    import semsynth.pipeline as pipeline_mod

    cam, frame = _room_without_stairs(7, 1_170_000)
    assert _stairs_labels(cam, frame) == []
    monkeypatch.setattr(pipeline_mod, "HIDDEN_FOOT_MIN_P", 0.85)
    assert _stairs_labels(cam, frame) == ["stairs_up"]


def test_a_hidden_foot_piece_beside_a_flight_joins_it():
    """Rendered room 1120020 (RealSense): a flight drawn by its first step, and above it, cut
    off by its own lower steps, a piece the network calls stairs at p = 0.97 whose foot they
    hide. The piece is that flight's upper part (Pipeline._join_flights): one segment on
    the flight, labelled stairs_up; without the merge the two are stairs_up apart."""
    from conftest import benchmark_module

    _, _, cam, frame, _ = benchmark_module("real_frames").rendered_room(20, 1_120_000)
    on, up = _stairs_on_flight(cam, frame)
    assert len(on) == 1 and len(up) == 1
    _, up = _stairs_on_flight(cam, frame, merge=False)
    assert len(up) >= 2


def test_a_flights_side_piece_gets_no_furniture_label_beside_the_flight(monkeypatch):
    """Rendered room 1460038 (RealSense): the flight's first steps are drawn stairs_up; its
    larger side piece, stairs at p = 0.955 with no tread of its own seen, took the best
    other class given "not stairs" (put_on) beside them. With the flight drawn beside it,
    the fallback is withheld: the piece is unlabelled (stairs_without_treads); without
    _no_furniture_by_flights it is put_on."""
    from conftest import benchmark_module

    import semsynth.pipeline as pipeline_mod

    _, _, cam, frame, _ = benchmark_module("real_frames").rendered_room(38, 1_460_000)
    on, up = _stairs_on_flight(cam, frame)
    assert up and not any(s["label"] and not s["label"].startswith("stairs") for s in on)
    side = max(on, key=lambda s: s["n_points"])
    assert side["raw_label"] == "stairs" and side["label"] is None and side["label_reason"] == "stairs_without_treads"
    monkeypatch.setattr(pipeline_mod, "_no_furniture_by_flights", lambda segments, labels: labels)
    on, _ = _stairs_on_flight(cam, frame)
    assert "put_on" in {s["label"] for s in on}

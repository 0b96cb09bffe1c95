"""Geometric features: exact values on constructed clouds, heights on semsynth.sim truth."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from semsynth.errors import InputError
from semsynth.perception import features, ground, segment
from semsynth.perception.camera import Camera, Pose
from semsynth.perception.features import FeatureThresholds, size_class
from semsynth.perception.segment import Segmentation
from semsynth.sim import make_scene, render

CAM = Camera.preset("kinect1")
POSES = [Pose(0.9, 0.0, 0.0), Pose(1.2, 20.0, 5.0), Pose(1.5, 45.0, 10.0), Pose(1.3, 30.0, -10.0)]


def box_cloud(rng, n=6000, x=(0.2, 0.6), y=(0.0, 0.8), z=(2.0, 2.5)):
    pts = np.stack([rng.uniform(*x, n), rng.uniform(*y, n), rng.uniform(*z, n)], axis=1).astype(np.float32)
    # the eight corners, so the hull is the rectangle exactly
    corners = np.array([[a, b, c] for a in x for b in y for c in z], dtype=np.float32)
    return np.concatenate([pts, corners])


def as_frame(*clouds):
    """Clouds -> an (H, W, 3) array and labels (one row per point, padded with NaN)."""
    n = sum(len(c) for c in clouds)
    w = 100
    h = -(-n // w) + 1
    pts = np.full((h * w, 3), np.nan, dtype=np.float32)
    labels = np.full(h * w, -1, dtype=np.int32)
    i = 0
    for k, c in enumerate(clouds):
        pts[i:i + len(c)] = c
        labels[i:i + len(c)] = k
        i += len(c)
    return pts.reshape(h, w, 3), Segmentation(labels.reshape(h, w), "test", len(clouds))


def test_values_on_a_box():
    rng = np.random.default_rng(0)
    box = box_cloud(rng)
    pts, seg = as_frame(box)
    (f,) = features.compute_features(pts, seg, FeatureThresholds(step=1))
    assert f.id == 0 and f.n_points == len(box)
    assert f.height_m == pytest.approx(np.percentile(box[:, 1], 90), abs=1e-6)
    assert f.min_y_m == pytest.approx(0.0, abs=1e-6)
    assert np.allclose(f.centroid_m, box.astype(np.float64).mean(axis=0), atol=1e-5)
    # 0.4 x 0.5 m footprint; the 5 mm grid puts vertices at cell centres (< 1 cell off)
    assert f.area_m2 == pytest.approx(0.2, abs=0.01)
    assert f.footprint_m.shape[1] == 2 and len(f.footprint_m) >= 4
    assert f.footprint_m[:, 0].min() == pytest.approx(0.2, abs=0.01)
    assert f.footprint_m[:, 0].max() == pytest.approx(0.6, abs=0.01)
    assert f.footprint_m[:, 1].min() == pytest.approx(2.0, abs=0.01)
    assert f.footprint_m[:, 1].max() == pytest.approx(2.5, abs=0.01)
    # counter-clockwise seen from above (x right, z forward): positive shoelace area
    x, z = f.footprint_m[:, 0], f.footprint_m[:, 1]
    assert 0.5 * np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z) > 0
    assert f.height_class == 1 and f.area_class == 0  # 0.72 m tall, 0.2 m^2: a chair-like box
    assert f.points.dtype == np.float32 and f.points.shape == (len(box), 3)


def test_several_segments_classes_and_subsampling():
    rng = np.random.default_rng(1)
    bed = box_cloud(rng, n=30000, x=(-1.0, 0.6), y=(0.0, 0.6), z=(2.0, 4.0))  # 3.2 m^2, 0.54 m
    dresser = box_cloud(rng, x=(1.0, 1.5), y=(0.0, 1.2), z=(2.0, 2.45))  # tall, 0.23 m^2
    sofa = box_cloud(rng, x=(-1.0, 0.0), y=(0.0, 0.8), z=(1.0, 1.9))  # 0.9 m^2
    pts, seg = as_frame(bed, dresser, sofa)
    t = FeatureThresholds(max_points=5000, step=1)
    fs = features.compute_features(pts, seg, t)
    assert [f.id for f in fs] == [0, 1, 2]
    bed_f, dresser_f, sofa_f = fs
    assert (bed_f.area_class, dresser_f.area_class, sofa_f.area_class) == (2, 0, 1)
    assert (bed_f.height_class, dresser_f.height_class, sofa_f.height_class) == (1, 2, 1)
    assert bed_f.n_points == len(bed) and len(bed_f.points) <= 5000
    assert bed_f.area_m2 == pytest.approx(3.2, abs=0.05)


def test_decimated_measurement_matches_full_resolution():
    fr, g, pg = staged("furniture", 1, POSES[1])
    seg = segment.segment(pg, g.occupied())
    full = features.compute_features(pg, seg, FeatureThresholds(step=1))
    fast = features.compute_features(pg, seg)  # default: every 2nd row and column
    assert [f.id for f in full] == [f.id for f in fast] and len(full) >= 3
    for a, b in zip(full, fast, strict=True):
        assert a.n_points == b.n_points == (seg.labels == a.id).sum()
    # the counts segment() hands over are the ones a histogram gives
    bare = features.compute_features(pg, Segmentation(seg.labels, "fast", seg.n_segments))
    assert [f.n_points for f in bare] == [f.n_points for f in fast]
    for a, b in zip(full, fast, strict=True):
        assert abs(a.height_m - b.height_m) < 0.01
        assert np.abs(a.centroid_m - b.centroid_m).max() < 0.01
        assert abs(a.area_m2 - b.area_m2) <= 0.05 * a.area_m2 + 0.002
        assert (a.height_class, a.area_class) == (b.height_class, b.area_class) or abs(a.area_m2 - 0.4) < 0.02
    # a segment too thin for the grid (one pixel wide) is measured on all its pixels
    labels = np.full(seg.labels.shape, -1, np.int32)
    rows = np.nonzero(np.isfinite(pg[:, 101, 1]))[0]
    labels[rows, 101] = 0
    (thin,) = features.compute_features(pg, Segmentation(labels, "thin", 1))
    assert thin.n_points == rows.size and len(thin.points) == rows.size


def test_size_class_boundaries_and_threshold_checks():
    assert [size_class(v, (0.45, 0.85)) for v in (0.0, 0.449, 0.45, 0.84, 0.85, 3.0)] == [0, 0, 1, 1, 2, 2]
    with pytest.raises(InputError):
        FeatureThresholds(height_m=(0.9, 0.5))
    with pytest.raises(InputError):
        FeatureThresholds(area_m2=(float("nan"), 1.0))


def test_empty_segmentation_and_shape_mismatch():
    pts = np.full((4, 5, 3), np.nan, dtype=np.float32)
    assert features.compute_features(pts, Segmentation(np.full((4, 5), -1, np.int32), "fast", 0)) == []
    with pytest.raises(InputError):
        features.compute_features(pts, Segmentation(np.full((5, 4), -1, np.int32), "fast", 0))


def test_degenerate_footprints():
    hull, area = features.footprint(np.array([1.0]), np.array([2.0]))
    assert area == 0.0 and len(hull) == 1
    hull, area = features.footprint(np.linspace(0, 1, 50), np.full(50, 2.0))  # a line
    assert area == pytest.approx(0.0, abs=0.02)
    hull, area = features.footprint(np.array([]), np.array([]))
    assert area == 0.0 and hull.shape == (0, 2)


@functools.cache
def staged(kind: str, seed: int, pose: Pose):
    fr = render(make_scene(seed, kind=kind), CAM, pose, noise=False)
    pts = CAM.backproject(fr.depth)
    g = ground.detect_ground(pts, CAM)
    return fr, g, g.pose.to_ground(pts)


def truth_height(fr, g, index: int) -> float:
    """The paper's height measured on the exact hit points of the object in range."""
    m = (fr.instance == index) & g.in_range & np.isfinite(fr.depth)
    return float(np.percentile(fr.points_ground[m][:, 1], 90))


CASES = [(kind, seed, pose) for kind in ("room", "furniture") for seed in range(2) for pose in POSES]


def test_height_error_with_true_segments_is_under_5cm():
    """Ground + features on noise-free frames, with the true instance masks as segments."""
    errors = []
    for kind, seed, pose in CASES:
        fr, g, pg = staged(kind, seed, pose)
        occ = g.occupied()
        labels = np.where(occ, fr.instance, -1).astype(np.int32)
        feats = {f.id: f for f in features.compute_features(pg, Segmentation(labels, "truth", 0))}
        for o in fr.objects:
            if o.kind == "wall" or ((fr.instance == o.index) & occ).sum() < 1000:
                continue
            errors.append(abs(feats[o.index].height_m - truth_height(fr, g, o.index)))
    assert len(errors) >= 30
    assert max(errors) <= 0.05


def test_height_error_through_the_fast_segmentation():
    """The whole geometric chain on noise-free frames: objects found by the fast
    segmentation (IoU >= 0.5) have their height within 5 cm unless the segmentation cut
    them in parts (an occluder in front, a toilet's tank apart from its bowl)."""
    errors, whole = [], []
    for kind, seed, pose in CASES:
        fr, g, pg = staged(kind, seed, pose)
        occ = g.occupied()
        seg = segment.segment(pg, occ)
        feats = {f.id: f for f in features.compute_features(pg, seg)}
        for o in fr.objects:
            om = (fr.instance == o.index) & occ
            if o.kind == "wall" or om.sum() < 1000:
                continue
            lab = seg.labels[om]
            lab = lab[lab >= 0]
            if not lab.size:
                continue
            k = int(np.bincount(lab).argmax())
            sm = seg.labels == k
            if (sm & om).sum() / (sm | om).sum() >= 0.5:
                errors.append(abs(feats[k].height_m - truth_height(fr, g, o.index)))
                whole.append((sm & om).sum() / om.sum() >= 0.9)
    errors, whole = np.array(errors), np.array(whole)
    # measured here: 48 objects, median error 2 mm, 45 within 5 cm
    assert len(errors) >= 30
    assert np.median(errors) <= 0.01
    assert np.mean(errors <= 0.05) >= 0.9
    assert (errors[whole] <= 0.05).all()  # every object found whole is within 5 cm


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    h=st.integers(1, 30),
    w=st.integers(1, 30),
    k=st.integers(0, 5),
    scale=st.floats(1e-4, 100.0),
    nan_frac=st.floats(0.0, 1.0),
)
def test_random_input_never_crashes(seed, h, w, k, scale, nan_frac):
    rng = np.random.default_rng(seed)
    pts = (scale * rng.standard_normal((h, w, 3))).astype(np.float32)
    pts[rng.random((h, w)) < nan_frac] = np.nan
    labels = rng.integers(-1, k + 1, (h, w)).astype(np.int32)
    fs = features.compute_features(pts, Segmentation(labels, "random", k + 1))
    valid = (labels >= 0) & np.isfinite(pts[..., 1])
    assert sum(f.n_points for f in fs) == valid.sum()
    for f in fs:
        assert f.area_m2 >= 0 and f.height_class in (0, 1, 2) and f.area_class in (0, 1, 2)
        assert f.min_y_m <= f.height_m + 1e-6
        assert np.isfinite(f.centroid_m).all() and len(f.points) <= f.n_points

"""The fusion head (semsynth.learning.fusion): its geometry features, its outputs, its file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from semsynth.classes import FINE_CLASSES, OUTPUT_SEMANTIC, SemanticClass
from semsynth.errors import InputError
from semsynth.learning import fusion
from semsynth.learning.classify import DEFAULT_WEIGHTS, FUSION_SUFFIX, load_default
from semsynth.learning.fusion import FEATURE_NAMES, FusionHead, geometry_features, head_inputs

F = {n: i for i, n in enumerate(FEATURE_NAMES)}


def _box(n=4000, size=(1.0, 0.5), z=(0.2, 0.8), at=(0.0, 2.0), yaw=0.0, seed=0):
    """Points filling a box (uniform), footprint ``size`` about ``at`` turned by ``yaw``."""
    rng = np.random.default_rng(seed)
    p = rng.uniform([-size[0] / 2, -size[1] / 2, z[0]], [size[0] / 2, size[1] / 2, z[1]], (n, 3))
    c, s = np.cos(yaw), np.sin(yaw)
    p[:, :2] = p[:, :2] @ np.array([[c, s], [-s, c]]) + np.asarray(at)
    return p


def test_geometry_features_of_a_known_box():
    g = geometry_features(_box()[None], np.array([4000]))[0]
    assert g.shape == (len(FEATURE_NAMES),)
    assert g[F["top_m"]] == pytest.approx(0.8, abs=0.005)
    assert g[F["bottom_m"]] == pytest.approx(0.2, abs=0.005)
    assert g[F["median_z_m"]] == pytest.approx(0.5, abs=0.02)
    # 5th-95th percentile spread of a uniform side is 0.9 of it
    assert np.exp(g[F["log_major_m"]]) == pytest.approx(0.9, abs=0.02)
    assert np.exp(g[F["log_minor_m"]]) == pytest.approx(0.45, abs=0.02)
    assert np.exp(g[F["log_area_m2"]]) == pytest.approx(0.9 * 0.45, rel=0.05)
    assert g[F["range_m"]] == pytest.approx(2.0, abs=0.05)
    assert g[F["log_points"]] == pytest.approx(np.log(4000))
    assert g[F["log_points_range2"]] == pytest.approx(np.log(4000) + 2 * np.log(g[F["range_m"]]))
    fr = g[[F[n] for n in FEATURE_NAMES if n.startswith("z_frac_")]]
    assert fr.sum() == pytest.approx(1.0)
    # uniform in 0.2-0.8: the 0.35-0.55 m bin holds a third of the points, nothing above 0.8 m
    assert fr[2] == pytest.approx(0.2 / 0.6, abs=0.03)
    assert fr[4:].sum() == 0
    assert g[F["top_fraction"]] == pytest.approx(0.05 / 0.6, abs=0.02)


def test_geometry_features_do_not_depend_on_yaw():
    a = geometry_features(_box(yaw=0.0)[None], np.array([4000]))[0]
    b = geometry_features(_box(yaw=1.1)[None], np.array([4000]))[0]
    np.testing.assert_allclose(a, b, atol=0.03)


def test_geometry_features_refuse_bad_input():
    with pytest.raises(InputError):
        geometry_features(np.zeros((2, 5)), np.array([5, 5]))
    with pytest.raises(InputError):
        geometry_features(_box()[None], np.array([0]))


def _head(seed=0, hidden=8, threshold=0.6) -> FusionHead:
    rng = np.random.default_rng(seed)
    n_in = len(FINE_CLASSES) + len(FEATURE_NAMES)
    layers = [(rng.normal(size=(n_in, hidden)), rng.normal(size=hidden)),
              (rng.normal(size=(hidden, len(OUTPUT_SEMANTIC))), rng.normal(size=len(OUTPUT_SEMANTIC)))]
    other = [(rng.normal(size=(n_in, len(OUTPUT_SEMANTIC))), rng.normal(size=len(OUTPUT_SEMANTIC)))]
    return FusionHead(tuple(FINE_CLASSES), rng.normal(size=n_in), rng.uniform(0.5, 2, n_in), [layers, other],
                      temperature=1.3, threshold=threshold)


def _net_probs(b, seed=1):
    p = np.random.default_rng(seed).dirichlet(np.ones(len(FINE_CLASSES)), b)
    return p.astype(np.float32)


def test_head_outputs_are_probabilities_and_match_a_hand_softmax():
    head = _head()
    subs = np.stack([_box(384, seed=k) for k in range(5)])
    counts = np.array([384, 1000, 50, 7000, 200])
    p = head.predict_proba(_net_probs(5), subs, counts)
    assert p.shape == (5, len(OUTPUT_SEMANTIC))
    np.testing.assert_allclose(p.sum(1), 1.0, atol=1e-12)
    assert (p >= 0).all()
    # by hand: standardise; member 1 dense, relu, dense; member 2 dense; mean; / T; softmax
    x = (head_inputs(_net_probs(5), subs, counts) - head.mean) / head.scale
    ((w1, b1), (w2, b2)), ((w3, b3),) = head.members
    z = ((np.maximum(x @ w1 + b1, 0) @ w2 + b2) + (x @ w3 + b3)) / 2 / head.temperature
    want = np.exp(z - z.max(1, keepdims=True))
    np.testing.assert_allclose(p, want / want.sum(1, keepdims=True), rtol=1e-9)


def test_save_and_load_round_trip(tmp_path):
    head = _head()
    path = head.save(tmp_path / "h.fusion.json")
    back = fusion.load(path)
    subs = np.stack([_box(384, seed=k) for k in range(3)])
    np.testing.assert_allclose(back.predict_proba(_net_probs(3), subs, np.array([400, 500, 600])),
                               head.predict_proba(_net_probs(3), subs, np.array([400, 500, 600])))
    assert back.threshold == head.threshold and back.temperature == head.temperature


def _write(tmp_path, d) -> str:
    p = tmp_path / "bad.fusion.json"
    p.write_text(d if isinstance(d, str) else json.dumps(d))
    return str(p)


@pytest.mark.parametrize("spoil", [
    lambda d: "{not json",
    lambda d: {**d, "format": "something-else"},
    lambda d: {k: v for k, v in d.items() if k != "members"},
    lambda d: {**d, "members": []},
    lambda d: {**d, "mean": d["mean"][:-1]},
    lambda d: {**d, "scale": [0.0] * len(d["scale"])},
    lambda d: {**d, "members": [d["members"][0][:1]]},  # hidden width where the outputs should be
    lambda d: {**d, "outputs": d["outputs"][:-1]},
    lambda d: {**d, "temperature": -1.0},
    lambda d: {**d, "threshold": 1.5},
    lambda d: {**d, "features": d["features"][:-1] + ["something_else"]},
    lambda d: {**d, "members": [[{"W": [[float("nan")] * len(d["members"][0][0]["b"])] * len(d["mean"]),
                                  "b": d["members"][0][0]["b"]}, d["members"][0][1]]]},
])
def test_load_refuses_a_malformed_file(tmp_path, spoil):
    path = _write(tmp_path, spoil(_head().to_dict()))
    with pytest.raises(InputError, match="bad.fusion.json"):
        fusion.load(path)


def test_load_refuses_a_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        fusion.load(tmp_path / "none.json")


def test_classifier_with_a_head_answers_other_and_uses_its_threshold(tmp_path):
    path = _head(threshold=0.42).save(tmp_path / "h.fusion.json")
    clf = load_default(fusion=path)
    assert clf.has_other and clf.threshold == 0.42 and clf.semantic_classes == OUTPUT_SEMANTIC
    # ground frame (y up): a seat-sized box and a wall-sized slab
    clouds = [_box(600, (0.5, 0.5), (0.0, 0.45))[:, [0, 2, 1]] * [1, 1, -1],
              _box(600, (3.0, 0.05), (0.0, 2.4), seed=3)[:, [0, 2, 1]] * [1, 1, -1]]
    preds = clf.predict_batch(clouds, frame="ground")
    prob, first, counts = clf.network_outputs(clouds, frame="ground")
    want = clf.fusion.predict_proba(prob, first, counts)
    for p, w in zip(preds, want, strict=True):
        assert set(p.probs) == set(OUTPUT_SEMANTIC)
        assert sum(p.probs.values()) == pytest.approx(1.0, abs=1e-6)
        assert p.prob == pytest.approx(w.max(), abs=1e-6)
        assert p.label == OUTPUT_SEMANTIC[int(w.argmax())]
        assert (p.fine_label is None) == (p.label == SemanticClass.OTHER)
    clf.set_fusion(None)  # off again: the network alone, its own classes
    assert not clf.has_other and clf.threshold is None
    assert set(clf.predict_batch(clouds, frame="ground")[0].probs) == set(OUTPUT_SEMANTIC[:-1])


def test_a_head_for_other_network_classes_is_refused(tmp_path):
    head = _head()
    bad = FusionHead(tuple(reversed(FINE_CLASSES)), head.mean, head.scale, head.members)
    clf = load_default(fusion=None)
    with pytest.raises(InputError, match="fitted on network classes"):
        clf.set_fusion(bad)


def test_the_shipped_head_loads_and_states_its_promise():
    path = DEFAULT_WEIGHTS.with_suffix(FUSION_SUFFIX)
    head = fusion.load(path)
    assert head.network_classes == tuple(FINE_CLASSES)
    assert head.threshold is not None and 0.0 < head.threshold < 1.0
    assert "at most 5%" in head.meta["promise"]


def test_the_pipeline_with_the_fusion_head_on_the_real_chair_frame(real_depth_path):
    """Pipeline(classifier="fusion"): the head's threshold is the pipeline's, every segment
    the network was asked about carries the head's answer (seven classes, other among them),
    the chair is still the only label drawn."""
    from semsynth.perception.camera import Camera
    from semsynth.pipeline import Pipeline

    pipe = Pipeline(camera=Camera.preset("kinect1"), classifier="fusion")
    assert pipe.classifier.fusion is not None and pipe.prob_threshold == pipe.classifier.fusion.threshold
    res = pipe.run(real_depth_path)
    drawn = [s for s in res.scene["segments"] if s["label"] is not None]
    assert [s["label"] for s in drawn] == ["sit"] and drawn[0]["prob"] >= pipe.prob_threshold
    asked = [lab.prediction for lab in res.labels if lab.prediction is not None]
    assert asked and all(set(p.probs) == set(OUTPUT_SEMANTIC) for p in asked)
    reasons = {s["label_reason"] for s in res.scene["segments"]} - {None}
    assert reasons <= {"below_threshold", "other", "wall", "stairs_without_treads"}


def test_fitting_the_head_without_training_or_validation_rooms_is_refused_at_the_door(capsys):
    """benchmarks/fusion_head.py: --train 0 and --scenes-train 0 leave nothing to fit on; the
    parser says so (exit 2) before any room is rendered."""
    from conftest import benchmark_module

    fusion_head = benchmark_module("fusion_head")
    for argv in (["--train", "0", "--scenes-train", "0"], ["--val", "0", "--scenes-val", "0"]):
        with pytest.raises(SystemExit) as exc:
            fusion_head.main(argv)
        assert exc.value.code == 2 and "needs training and validation segments" in capsys.readouterr().err

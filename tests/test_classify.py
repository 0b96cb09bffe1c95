"""The shipped classifier: API, input checks, invariances, held-out accuracy, the real
chair, and the ``semsynth classify`` command."""

import json

import numpy as np
import pytest

from semsynth.classes import FINE_CLASSES, NETWORK_CLASSES, SEMANTIC_OF
from semsynth.errors import InputError
from semsynth.learning import shapes
from semsynth.learning.classify import MIN_POINTS, Prediction, ground_to_zup, load, load_default
from semsynth.learning.shapes.views import partial_cloud, whole_cloud


@pytest.fixture(scope="module")
def clf():
    return load_default(fusion=False)  # the network alone (tests/test_fusion.py: the head on top)


@pytest.fixture(scope="module")
def held_out_whole():
    """100 whole clouds of held-out styles (never trained on), about 7 per class."""
    rng = np.random.default_rng(12345)
    out = []
    for k in range(100):
        fine = FINE_CLASSES[k % 14]
        style = shapes.HELD_OUT[fine][k // 14 % len(shapes.HELD_OUT[fine])]
        out.append((fine, whole_cloud(shapes.generate(fine, rng, style), 2048, rng)))
    return out


def test_prediction_fields(clf):
    rng = np.random.default_rng(0)
    pred = clf.predict(whole_cloud(shapes.generate("chair", rng), 2048, rng))
    assert isinstance(pred, Prediction)
    assert pred.label in NETWORK_CLASSES and pred.fine_label in FINE_CLASSES
    assert SEMANTIC_OF[pred.fine_label] == pred.label or pred.prob < 0.9
    assert 0 < pred.prob <= 1 and pred.prob == pytest.approx(pred.probs[pred.label])
    assert sum(pred.probs.values()) == pytest.approx(1.0, abs=1e-4)
    assert pred.prob >= pred.fine_prob - 1e-6  # a semantic class holds at least its fine class's mass
    assert set(pred.to_dict()) == {"label", "fine_label", "prob", "fine_prob", "probs"}


def test_held_out_whole_cloud_accuracy(clf, held_out_whole):
    preds = clf.predict_batch([p for _, p in held_out_whole])
    sem = np.mean([p.label == SEMANTIC_OF[f] for (f, _), p in zip(held_out_whole, preds, strict=True)])
    fine = np.mean([p.fine_label == f for (f, _), p in zip(held_out_whole, preds, strict=True)])
    # measured here: 100/100 semantic and fine (the model card: 99.5 % / 99.4 % on all
    # 1,120 held-out whole clouds); two errors in 100 are allowed
    assert sem >= 0.98, sem
    assert fine >= 0.98, fine


def test_held_out_partial_accuracy(clf):
    rng = np.random.default_rng(777)
    clouds, truth = [], []
    while len(clouds) < 56:
        fine = FINE_CLASSES[len(clouds) % 14]
        p = partial_cloud(shapes.generate(fine, rng, str(rng.choice(shapes.HELD_OUT[fine]))), rng)
        if p is not None:
            clouds.append(p)
            truth.append(SEMANTIC_OF[fine])
    preds = clf.predict_batch(clouds)
    acc = np.mean([p.label == t for p, t in zip(preds, truth, strict=True)])
    # measured here 51/56 = 0.911 (the model card: 0.932 on the 3,360 held-out partial clouds)
    assert acc >= 0.89, acc
    # as the pipeline labels (right class and p >= 0.85): measured 47/56 = 0.839 here, 0.785 on
    # the card's 3,360; the README reports this share beside the accuracy
    labelled = np.mean([p.label == t and p.prob >= 0.85 for p, t in zip(preds, truth, strict=True)])
    assert 0.78 <= labelled <= acc, labelled


def test_batch_equals_single_and_is_deterministic(clf, held_out_whole):
    clouds = [p for _, p in held_out_whole[:5]]
    batch = clf.predict_batch(clouds)
    for c, b in zip(clouds, batch, strict=True):
        single = clf.predict(c)
        assert single.label == b.label and single.prob == pytest.approx(b.prob, abs=1e-5)
    assert clf.predict_batch([]) == []


def test_invariant_to_position_and_any_n(clf, held_out_whole):
    _, cloud = held_out_whole[3]
    base = clf.predict(cloud)
    moved = clf.predict(cloud + np.array([4.0, -2.0, 0.5]))
    assert moved.label == base.label and moved.prob == pytest.approx(base.prob, abs=1e-4)
    # any N from 50 to 200,000: resampled inside
    rng = np.random.default_rng(0)
    few = clf.predict(cloud[rng.choice(len(cloud), MIN_POINTS, replace=False)])
    many = clf.predict(np.repeat(cloud, 90, axis=0) + rng.normal(0, 0.002, (len(cloud) * 90, 3)))
    assert few.label in NETWORK_CLASSES and many.label == base.label


def test_size_is_read_in_metres_and_ignored_in_other_units(clf, held_out_whole):
    """The shipped model reads the segment's metric size; a cloud in millimetres (or a
    unit-sphere CAD model) is no furniture's size in metres and is classified by shape alone."""
    assert clf.model.n_size == 4
    _, cloud = held_out_whole[5]
    size, size_mm = clf.size_features([cloud, cloud * 1000])
    assert size[3] == 1.0 and 0.1 < np.exp(size[0]) < 3.0  # height in metres
    assert (size_mm == 0).all()
    assert clf.predict(cloud * 1000).label in NETWORK_CLASSES
    # the trained network uses its size inputs: the same shape, told another size, scores otherwise
    import torch

    x = torch.from_numpy(clf._prepare(cloud, "zup", None)[0])
    size = torch.from_numpy(size).expand(len(x), -1)
    with torch.inference_mode():
        told = clf.model(x, size)[0]
        bigger = clf.model(x, size + torch.tensor([0.7, 0.7, 0.7, 0.0]))[0]
    assert (told - bigger).abs().max() > 0.1


def test_ground_frame_input(clf, held_out_whole):
    _, cloud = held_out_whole[7]
    ground = cloud[:, [0, 2, 1]] * [1, 1, -1]  # (x, y_up, z) with z = -y_zup: inverse of ground_to_zup
    assert np.allclose(ground_to_zup(ground), cloud, atol=1e-6)
    assert clf.predict(ground, frame="ground").prob == pytest.approx(clf.predict(cloud).prob, abs=1e-5)


@pytest.mark.parametrize("bad", [np.zeros((0, 3)), np.zeros((100, 2)), np.zeros((10, 3)), np.ones((49, 3)),
                                 np.full((100, 3), np.nan), np.r_[np.random.rand(99, 3), [[np.inf, 0, 0]]],
                                 np.ones((100, 3)), [["a", "b", "c"]] * 60, np.zeros((5, 100, 3))])
def test_bad_input(clf, bad):
    with pytest.raises(InputError):
        clf.predict(bad)
    with pytest.raises(ValueError):  # InputError is a ValueError
        clf.predict_batch([np.random.rand(100, 3), bad])


def test_frame_argument_and_weights_errors(clf, tmp_path):
    with pytest.raises(InputError):
        clf.predict(np.random.rand(100, 3), frame="camera")
    with pytest.raises(InputError, match="not found"):
        load(tmp_path / "none.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="not a SemSynth weights file"):
        load(tmp_path / "junk.pt")


class _Payload:
    """Unpickling this runs ``open(marker, "w")``: what an untrusted pickle could do."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_weights_file_is_loaded_without_running_its_pickle(tmp_path):
    """``--weights FILE`` is loaded with torch's weights-only unpickler: a file whose pickle
    calls a function is refused (InputError) and the function never runs."""
    import torch

    marker = tmp_path / "ran"
    torch.save({"model": {}, "meta": {"model": {}}, "x": _Payload(marker)}, tmp_path / "evil.pt")
    with pytest.raises(InputError, match="not a SemSynth weights file"):
        load(tmp_path / "evil.pt")
    assert not marker.exists()


def test_shipped_weights_are_small_and_documented(clf, held_out_whole):
    """The model card (pointnet_semsynth.json) describes the model that loads: its classes,
    size and input, and an accuracy the model reproduces on fresh held-out clouds."""
    from semsynth.learning.classify import DEFAULT_WEIGHTS

    assert DEFAULT_WEIGHTS.stat().st_size < 4 * 2**20
    card = json.loads(DEFAULT_WEIGHTS.with_suffix(".json").read_text())
    assert card["classes"] == list(FINE_CLASSES) == list(clf.classes)
    assert card["model"] == clf.meta["model"] and card["points"] == clf.points and card["views"] == clf.views
    assert card["parameters"] == sum(p.numel() for p in clf.model.parameters())
    assert card["held_out_styles"] == {k: list(v) for k, v in shapes.HELD_OUT.items()}
    preds = clf.predict_batch([p for _, p in held_out_whole])
    sem = np.mean([p.label == SEMANTIC_OF[f] for (f, _), p in zip(held_out_whole, preds, strict=True)])
    assert abs(sem - card["test"]["whole"]["semantic"]) <= 0.02, (sem, card["test"]["whole"])


def test_real_chair_segment(clf, real_depth_path):
    """The chair of the real Kinect frame (segmented by the pipeline) is labelled sit."""
    from semsynth.perception.camera import Camera
    from semsynth.pipeline import Pipeline

    res = Pipeline(camera=Camera.preset("kinect1"), classifier=None).run(real_depth_path)
    # the chair: the biggest segment between 0.6 and 1.1 m tall whose centre is in front of the camera
    cands = [s for s in res.segments if 0.6 < s.height_m < 1.1 and abs(s.centroid_m[0] - 0.2) < 0.4
             and s.n_points > 2000]
    assert cands
    chair = max(cands, key=lambda s: s.n_points)
    pred = clf.predict(chair.points, frame="ground")
    assert pred.label == "sit" and pred.prob > 0.85, pred


def test_real_frame_has_no_false_labels(clf, real_depth_path):
    """Besides the chair, the real frame holds a wall, curtains and floor clutter: none of
    them may be drawn as furniture (the shape-only model labelled three of them: a desk, a
    sofa and stairs). The walls are found by their geometry (label_reason "wall"); the
    curtains and the clutter stay below the threshold (measured: the curtains put_in at
    0.836, the clutter <= 0.34), with no rule for tall segments cut by the image's top."""
    from semsynth.perception.camera import Camera
    from semsynth.pipeline import PROB_THRESHOLD, Pipeline

    res = Pipeline(camera=Camera.preset("kinect1")).run(real_depth_path)
    labelled = [s for s in res.scene["segments"] if s["label"] is not None]
    assert len(labelled) == 1 and labelled[0]["label"] == "sit", labelled
    assert 0.6 < labelled[0]["height_m"] < 1.1
    wall = max(res.scene["segments"], key=lambda s: s["n_points"])
    # the wall: rejected by the network itself when it was one segment with the curtains
    # (p = 0.33); segmented apart as the room's wall (perception.walls) the network calls it
    # stairs at p = 0.97 (measured), and the wall rule (and the missing treads) keep it off;
    # walls are not classified at all; with the fusion head on (an option) it is "other"
    assert wall["height_m"] > 1.4 and wall["label"] is None
    assert wall["label_reason"] in ("wall", "other") or wall["prob"] < 0.85
    on_wall = {s["id"] for s in res.scene["segments"] if s["label_reason"] == "wall"}
    assert on_wall  # the room's wall is found as one
    # the network alone, besides the chair and the walls: nothing passes the threshold
    preds = clf.predict_batch([s.points for s in res.segments], frame="ground")
    passed = [(s.id, p.label, round(p.prob, 3)) for s, p in zip(res.segments, preds, strict=True)
              if p.prob >= PROB_THRESHOLD and s.id != labelled[0]["id"] and s.id not in on_wall]
    assert not passed, passed
    assert all(s["label_reason"] != "cut_by_image_top" for s in res.scene["segments"])


def test_cli_classify(tmp_path, capsys, held_out_whole):
    from semsynth.cli import main

    np.save(tmp_path / "a.npy", held_out_whole[0][1])
    m = shapes.generate("bathtub", np.random.default_rng(0), "built_in/oval")
    m.vertices = ground_to_zup(m.vertices)  # OFF files stand with +z up
    m.export(tmp_path / "b.off")
    assert main(["classify", str(tmp_path / "a.npy"), str(tmp_path / "b.off"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["file"].rsplit("/", 1)[1] for r in out] == ["a.npy", "b.off"]
    assert all(r["label"] in NETWORK_CLASSES for r in out)
    assert main(["classify", str(tmp_path / "a.npy")]) == 0
    assert "a.npy:" in capsys.readouterr().out
    (tmp_path / "c.obj").write_text("this is not a mesh\n")
    np.save(tmp_path / "d.npy", np.zeros((10, 3)))
    for bad in ("c.obj", "d.npy", "missing.ply", "e.txt"):
        assert main(["classify", str(tmp_path / bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and bad in err


def test_batched_prep_is_the_per_view_rule(clf):
    """The batch's normalisation (normalize_views) and the resample-then-turn order of
    _prepare give the very numbers of the training rule: resample, turn to +z up, turn
    about the vertical, pointnet.normalize, one view at a time."""
    from semsynth.learning.classify import normalize_views
    from semsynth.learning.pointnet import normalize, resample

    rng = np.random.default_rng(3)
    clouds = [(rng.normal(size=(n, 3)) * rng.uniform(0.05, 2, 3) + rng.uniform(-3, 3, 3)).astype(np.float32)
              for n in (60, 383, 384, 5000, 20000)]
    batch = np.stack([c[:384] if len(c) >= 384 else resample(c, 384, rng) for c in clouds])
    assert np.array_equal(normalize_views(batch), np.stack([normalize(v) for v in batch]))
    for c in clouds:
        got, first = clf._prepare(c, "ground", None)
        for v in range(clf.views):
            sub = ground_to_zup(resample(c, clf.points, np.random.default_rng(v)))
            a = 2 * np.pi * v / clf.views
            turn = np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]], np.float32)
            assert np.array_equal(got[v], normalize(sub @ turn))
            if v == 0:
                assert np.array_equal(first, sub)


def test_resamples_are_the_seeded_ones_in_every_thread(clf):
    """_prepare restores each view's seeded generator instead of seeding anew, one per
    thread: many threads at once get default_rng(v)'s draws, as one thread does."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(4)
    clouds = [rng.normal(size=(n, 3)).astype(np.float32) for n in (70, 500, 3000, 12000)] * 4
    want = [clf._prepare(c, "ground", None)[0] for c in clouds]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda c: clf._prepare(c, "ground", None)[0], clouds))
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


def test_sure_at_skips_only_views_that_cannot_matter(clf, held_out_whole):
    """``sure_at``: a cloud keeps its first view alone only where no mean over the two views
    could reach the threshold (first view under 2 x 0.85 - 1); the others get both views,
    the same probabilities; sure or not is the same for every cloud."""
    rng = np.random.default_rng(7)  # blobs and slabs of no furniture: the network is unsure
    clouds = [p for _, p in held_out_whole[:30]] + [rng.random((800, 3)) * rng.uniform(0.2, 2.0, 3) for _ in range(20)]
    full = clf.predict_batch(clouds)
    lazy = clf.predict_batch(clouds, sure_at=0.85)
    one = load_default(views=1, fusion=False).predict_batch(clouds)  # view 0 alone: the same draw
    assert clf.skips_views and clf.views == 2
    skipped = 0
    for f, z, o in zip(full, lazy, one, strict=True):
        if o.prob < 0.70 - 1e-4:
            skipped += 1
            assert z.label == o.label and z.prob == pytest.approx(o.prob, abs=1e-6)
            assert f.prob < 0.85
        else:
            assert z.label == f.label and z.prob == pytest.approx(f.prob, abs=1e-6)
    assert 0 < skipped < len(clouds)
    assert not load_default(views=1).skips_views  # nothing to skip with one view

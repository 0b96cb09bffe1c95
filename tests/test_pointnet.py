"""PointNet: shapes, T-Net start, BN folding, regulariser, width; the training loop with
checkpoints, resume and metrics (a tiny model for a few steps)."""

import json

import numpy as np
import pytest
import torch

from semsynth.errors import InputError
from semsynth.learning.dataset import CLUTTER, batch_sizes, load_or_make
from semsynth.learning.evaluate import class_report
from semsynth.learning.pointnet import (
    PointNet,
    feature_transform_regularizer,
    fold_batchnorm,
    load_widened,
    max_pool,
    n_parameters,
    normalize,
    normalize_with_scale,
    quantiles,
    size_features,
)
from semsynth.learning.train import TrainConfig, augment, loss_fn, train


def test_forward_shapes_and_identity_start():
    torch.manual_seed(0)
    m = PointNet(14, width=0.125).eval()
    x = torch.randn(3, 200, 3)
    logits, t_feat = m(x)
    assert logits.shape == (3, 14) and t_feat.shape == (3, 8, 8)
    # T-Nets start at the identity transform (their last layer is zero-initialised)
    assert torch.allclose(m.input_tnet(x), torch.eye(3).expand(3, 3, 3))
    assert PointNet(6, width=0.125, feature_transform=False)(x)[1] is None


def test_width_scales_the_model():
    small, big = n_parameters(PointNet(14, 0.125)), n_parameters(PointNet(14, 0.25))
    assert 3 * small < big < 5 * small  # most weights grow with width squared
    assert 3.3e6 < n_parameters(PointNet(40, 1.0)) < 3.6e6  # the paper's model has about 3.5 M


def test_permutation_invariance_without_tnet_subset():
    m = PointNet(5, width=0.125, tnet_points=None).eval()
    x = torch.randn(2, 100, 3)
    perm = torch.randperm(100)
    with torch.no_grad():
        assert torch.allclose(m(x)[0], m(x[:, perm])[0], atol=1e-5)


def test_bn_folding_matches_eval_model():
    torch.manual_seed(1)
    m = PointNet(14, width=0.25)
    opt = torch.optim.SGD(m.parameters(), lr=0.05)
    for _ in range(3):  # move BN statistics and weights off their initial values
        loss = m(torch.randn(8, 128, 3) * 2 + 0.5)[0].logsumexp(1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    m.eval()
    f = fold_batchnorm(m)
    x = torch.randn(4, 128, 3)
    with torch.no_grad():
        a, b = m(x)[0], f(x)[0]
    assert torch.allclose(a, b, atol=1e-4)
    assert not any(isinstance(mod, torch.nn.BatchNorm1d) for mod in f.modules())
    assert any(isinstance(mod, torch.nn.BatchNorm1d) for mod in m.modules())  # original untouched


def test_folded_max_pool_gives_the_plain_layers_numbers():
    """max_pool's inference path (ReLU after the max, the last layer a few clouds at a
    time) must give exactly what the plain layers give (grad enabled: the plain path)."""
    torch.manual_seed(2)
    m = PointNet(14, width=0.25, n_size=4)
    for mod in m.modules():  # batch norms away from the identity, some scales negative
        if isinstance(mod, torch.nn.BatchNorm1d):
            mod.running_mean.normal_()
            mod.running_var.uniform_(0.5, 2.0)
            mod.weight.data.normal_()
    f = fold_batchnorm(m.eval())
    for b, n in ((1, 50), (7, 384), (18, 384), (5, 1000)):  # one block, several, a partial last one
        x, size = torch.randn(b, n, 3), torch.randn(b, 4)
        plain = f(x, size)[0]  # autograd on: the plain layers
        with torch.inference_mode():
            fast = f(x, size)[0]
            assert torch.equal(fast, plain.detach())
            assert torch.equal(max_pool(f.mlp2, f.mlp1(x)), f.mlp2(f.mlp1(x)).amax(dim=1))


def test_quantiles_are_torch_quantile():
    gen = torch.Generator().manual_seed(0)
    for i, n in enumerate((1, 2, 5, 383, 384, 1000) * 20):
        v = torch.randn(4, 3, n, generator=gen) * 10.0 ** (i % 5 - 2)
        if i % 3 == 0:
            v[1, 2, i % n] = float("nan")  # a row with a NaN gives NaN
        if i % 4 == 0:
            v[0, 0] = 0.5  # ties
        want = torch.quantile(v, torch.tensor((0.01, 0.5, 0.99)), dim=2)
        got = quantiles(v, (0.01, 0.5, 0.99))
        assert torch.equal(got.isnan(), want.isnan())
        assert torch.equal(got.nan_to_num(7.0), want.nan_to_num(7.0))


def test_regulariser():
    q, _ = torch.linalg.qr(torch.randn(2, 8, 8))
    assert feature_transform_regularizer(q) < 1e-8
    assert feature_transform_regularizer(2 * torch.eye(8)[None]) == pytest.approx(8 * 9.0)


def test_normalize_into_unit_sphere():
    p = normalize(np.random.default_rng(0).normal(5, 3, (500, 3)))
    assert np.allclose(p.mean(0), 0, atol=1e-5) and np.isclose(np.linalg.norm(p, axis=1).max(), 1.0)


def test_augment_keeps_unit_sphere_and_z_roughly_up():
    gen = torch.Generator().manual_seed(0)
    x = torch.from_numpy(np.stack([normalize(np.random.default_rng(i).random((256, 3)) * [1, 1, 3])
                                   for i in range(4)]))
    y = augment(x, gen)
    r = y.norm(dim=2).amax(1)
    assert ((r > 0.95) & (r < 1.1)).all()
    # yaw and mirror only move x, y; the tall z axis stays the long one
    assert (y[..., 2].std(1) > y[..., 0].std(1)).all()


def _box(rng, dims, n=4000):
    """Points on the faces of a dims = (x, y, z) box, +z up."""
    p = rng.random((n, 3)) * dims
    face = rng.integers(0, 3, n)
    p[np.arange(n), face] = rng.integers(0, 2, n) * np.asarray(dims)[face]
    return p


def test_size_features_measure_height_and_footprint_in_metres():
    rng = np.random.default_rng(0)
    box = _box(rng, (1.6, 0.5, 0.8))
    f = size_features(box).numpy()
    assert f[3] == 1.0  # known
    assert np.exp(f[:3]) == pytest.approx([0.8, 1.6, 0.5], rel=0.05)  # height, major, minor
    # the same box turned about the vertical and moved: the same features
    a = 0.9
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    assert size_features(box @ rot.T + [3.0, -7.0, 0.4]).numpy() == pytest.approx(f, abs=0.03)
    # batched equals one by one
    both = size_features(torch.from_numpy(np.stack([box, box * 0.5])).float())
    assert torch.allclose(both[0], torch.from_numpy(f), atol=1e-5)
    assert np.exp(both[1, :3].numpy()) == pytest.approx([0.4, 0.8, 0.25], rel=0.05)


@pytest.mark.parametrize("units", [1000.0, 100.0, 1e-3])
def test_size_features_unknown_when_not_furniture_in_metres(units):
    box = _box(np.random.default_rng(1), (0.5, 0.5, 0.45)) * units  # a stool in mm, cm, or shrunk
    assert (size_features(box) == 0).all()


def test_size_features_change_the_answer_and_warm_start_is_exact():
    torch.manual_seed(2)
    old = PointNet(14, width=0.125).eval()
    new = PointNet(14, width=0.125, n_size=4).eval()
    load_widened(new, old.state_dict())
    x = torch.randn(3, 128, 3)
    size = torch.randn(3, 4)
    with torch.no_grad():
        # the new size inputs start with zero weights: the widened model is the old one
        assert torch.allclose(old(x)[0], new(x, size)[0], atol=1e-5)
        assert torch.allclose(new(x)[0], new(x, torch.zeros(3, 4))[0])
        new.head[0].linear.weight[:, -4:] = 1.0
        assert not torch.allclose(new(x, size)[0], new(x)[0])
    with pytest.raises(ValueError, match="cannot load"):
        load_widened(PointNet(14, width=0.25), old.state_dict())


def test_cached_samples_keep_their_metric_size(tiny_cfg):
    ds = load_or_make("val", 1, 1, 0, tiny_cfg["cache_dir"])
    assert ds.scale is not None and ds.scale.shape == (len(ds),) and (ds.scale > 0.1).all()
    again = load_or_make("val", 1, 1, 0, tiny_cfg["cache_dir"])  # from the cache
    assert np.array_equal(again.scale, ds.scale)
    idx = np.arange(len(ds))
    x = torch.from_numpy(ds.points.astype(np.float32))
    f = batch_sizes(x, ds.scale, idx, None)
    metric = ds.points.astype(np.float32) * ds.scale[:, None, None]
    assert torch.allclose(f, size_features(torch.from_numpy(metric)), atol=1e-4)
    assert (f[:, 3] == 1).all()  # every generated piece of furniture is furniture-sized
    # training jitters the sizes a little and hides them now and then
    g = batch_sizes(x, ds.scale, idx, torch.Generator().manual_seed(0))
    shown = g[:, 3] == 1
    assert torch.allclose(g[shown, :3], f[shown, :3], atol=0.3) and (g[~shown] == 0).all()
    assert batch_sizes(x, None, idx, None).abs().sum() == 0  # ModelNet: size unknown
    p, r = normalize_with_scale(metric[0])
    assert np.isclose(np.linalg.norm(p, axis=1).max(), 1.0) and r > 0


def test_outlier_exposure_loss_wants_the_uniform_distribution():

    y = torch.tensor([CLUTTER, CLUTTER])
    uniform = torch.zeros(2, 14)
    peaked = torch.zeros(2, 14)
    peaked[:, 3] = 8.0
    assert loss_fn(uniform, None, y, "fine") < loss_fn(peaked, None, y, "fine")
    assert loss_fn(uniform[:, :6], None, y, "semantic") < loss_fn(peaked[:, :6], None, y, "semantic")
    # furniture samples are unchanged by clutter in the batch: a right answer costs little
    mixed = torch.tensor([3, CLUTTER])
    right = torch.zeros(2, 14)
    right[0, 3] = 8.0
    assert loss_fn(right, None, mixed, "fine") < loss_fn(right.roll(1, dims=1), None, mixed, "fine")
    assert torch.isfinite(loss_fn(right, None, torch.tensor([3, 5]), "fine"))


def test_cached_sets_hold_furniture_or_clutter(tiny_cfg):

    ds = load_or_make("test", 0, 1, 0, tiny_cfg["cache_dir"], clutter_meshes=4)
    assert (ds.fine == CLUTTER).all() and len(ds) >= 4
    assert {"plant", "leaning_board"} == set(ds.styles)  # the test set: held-out kinds only
    with pytest.raises(ValueError):
        load_or_make("test", 2, 1, 0, tiny_cfg["cache_dir"], clutter_meshes=4)


def test_class_report():
    rep = class_report(np.array([0, 0, 1, 1]), np.array([0, 1, 1, 1]), ("a", "b"))
    assert rep["accuracy"] == 0.75 and rep["per_class"]["a"]["recall"] == 0.5
    assert rep["per_class"]["b"]["precision"] == pytest.approx(2 / 3) and rep["confusion"] == [[1, 1], [0, 2]]


@pytest.fixture(scope="module")
def tiny_cfg(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    return dict(out_dir=str(root / "run"), epochs=2, points=64, width=0.125, train_per_class=4, val_per_class=2,
                test_per_class=2, partial_per_mesh=1, cache_dir=str(root / "cache"), progress=False, threads=1,
                batch_size=8, clutter_train=8, clutter_val=4, clutter_test=4)


def test_train_writes_checkpoints_and_metrics_then_resumes(tiny_cfg):
    res = train(TrainConfig(**tiny_cfg))
    out = res.out_dir
    for name in ("last.pt", "best.pt", "metrics.json", "train_log.jsonl", "confusion_test_partial_semantic.png",
                 "confusion_test_whole_fine.png"):
        assert (out / name).exists(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert len(metrics["history"]) == 2 and metrics["n_train"] > 50
    rep = metrics["test"]["partial"]["semantic"]
    assert set(rep["per_class"]) == {"sit", "put_on", "put_in", "bathtub", "toilet", "stairs"}
    assert 0.0 <= rep["accuracy"] <= 1.0 and sum(map(sum, rep["confusion"])) == rep["n"]
    assert metrics["test"]["whole"]["fine"]["n"] == 28  # 14 classes x 2 held-out meshes, one whole cloud each
    # the test set holds held-out styles only; train and val never do
    assert metrics["meta"]["held_out_styles"]["chair"]
    # clutter: scored by how much of it is rejected, test on the held-out kinds only
    clut = metrics["test"]["clutter"]
    assert clut["n"] == 8 and 0.0 <= clut["rejected"] <= 1.0
    assert set(clut["rejected_by_kind"]) == set(metrics["meta"]["clutter_held_out"])
    assert set(metrics["val"]["clutter"]["rejected_by_kind"]).isdisjoint(metrics["meta"]["clutter_held_out"])
    assert 0.0 <= rep["labelled_correctly"] <= rep["accuracy"]
    # resume: two more epochs continue the history instead of starting over
    res2 = train(TrainConfig(**{**tiny_cfg, "epochs": 4, "resume": True}))
    log = [json.loads(ln) for ln in (out / "train_log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == [1, 2, 3, 4]
    assert res2.epochs_done == 4 and len(res2.metrics["history"]) == 4


def test_train_semantic_classes(tiny_cfg, tmp_path):
    res = train(TrainConfig(**{**tiny_cfg, "out_dir": str(tmp_path / "sem"), "classes": "semantic", "epochs": 1}))
    assert "fine" not in res.metrics["test"]["whole"]
    assert len(res.metrics["test"]["whole"]["semantic"]["labels"]) == 6


def test_train_other_class_on_room_segments(tiny_cfg, tmp_path):
    """The explicit other output, clutter trained as "other", room segments joined; warm
    start from a 14-output checkpoint; rooms reported per split, selection on validation."""
    first = train(TrainConfig(**{**tiny_cfg, "out_dir": str(tmp_path / "base"), "epochs": 1}))
    cfg = {**tiny_cfg, "out_dir": str(tmp_path / "other"), "epochs": 1, "other": True, "room_train": 2,
           "room_val": 1, "room_test": 1, "init_from": str(first.out_dir / "best.pt"), "balance": 0.5,
           "room_select": "balanced"}
    res = train(TrainConfig(**cfg))
    m = res.metrics
    assert m["meta"]["classes"][-1] == "other" and m["meta"]["model"]["n_classes"] == 15
    assert "room" in m["val_rooms"] and "val_room_semantic" in m["history"][0]
    assert 0.0 <= m["history"][0]["val_room_balanced"] <= 1.0
    rep = m["test"]["all"]["semantic"]
    assert rep["labels"][-1] == "other" and rep["per_class"]["other"]["support"] > 0  # clutter counts as other
    assert 0.0 <= rep["labelled_wrongly"] <= 1.0
    with pytest.raises(InputError):  # room segments hold other samples: not without the other output
        train(TrainConfig(**{**cfg, "other": False, "out_dir": str(tmp_path / "no")}))


def test_train_room_segments_as_outliers(tiny_cfg, tmp_path):
    """Without the other output, room segments join with room_other="uniform": their
    structure and clutter become outliers (scored as rejected), furniture keeps its class,
    and the 14 outputs stay; selection reads the rooms' right labels and rejections."""
    cfg = {**tiny_cfg, "out_dir": str(tmp_path / "oe"), "epochs": 1, "room_train": 2, "room_val": 1,
           "room_test": 1, "room_other": "uniform"}
    res = train(TrainConfig(**cfg))
    m = res.metrics
    assert m["meta"]["model"]["n_classes"] == 14 and "other" not in m["meta"]["classes"]
    h = m["history"][0]
    assert 0.0 <= h["val_room_clutter_rejected"] <= 1.0
    lc = h["val_room_labelled_correctly"]
    assert np.isclose(h["val_semantic"], 0.5 * (h["val_cloud_semantic"] + 0.5 * (lc + h["val_room_clutter_rejected"])))
    assert m["val_rooms"]["clutter"]["n"] > 0  # the rooms' walls, doors, ... are outliers
    with pytest.raises(InputError):  # no rule for the rooms' other segments: refused
        train(TrainConfig(**{**cfg, "room_other": None, "out_dir": str(tmp_path / "no")}))
    with pytest.raises(InputError):
        train(TrainConfig(**{**cfg, "other": True, "out_dir": str(tmp_path / "both")}))


def test_balanced_weights_shrink_the_big_groups():
    from semsynth.learning.train import balanced_weights

    y = np.array([14] * 90 + [0] * 10)
    kind = np.array([2] * 90 + [1] * 10)
    share = lambda w: (w[:90].sum(), w[90:].sum())  # noqa: E731
    assert np.allclose(share(balanced_weights(y, kind, 0.0)), (0.9, 0.1))
    assert np.allclose(share(balanced_weights(y, kind, 1.0)), (0.5, 0.5))
    big, small = share(balanced_weights(y, kind, 0.5))
    assert np.isclose(big / small, 3.0)  # sqrt(90) / sqrt(10)
    assert np.isclose(balanced_weights(y, kind, 0.5).sum(), 1.0)


def test_train_bad_config(tmp_path):
    with pytest.raises(InputError):
        train(TrainConfig(out_dir=str(tmp_path), classes="coarse"))
    with pytest.raises(InputError):
        train(TrainConfig(out_dir=str(tmp_path), data="shapenet"))


def test_train_command_defaults_are_the_config_defaults():
    """The CLI repeats TrainConfig's defaults (so that `semsynth --help` need not import
    torch); they must not drift apart."""
    from dataclasses import fields

    from semsynth.cli import build_parser

    args = vars(build_parser().parse_args(["train", "--out", "x"]))
    args["data"] = args["data"][0]  # "--data modelnet PATH" takes two words
    for f in fields(TrainConfig):
        if f.name in args:
            assert args[f.name] == f.default, f.name
    assert args["no_size_features"] is (not TrainConfig.size_features)
    assert sum(f.name in args for f in fields(TrainConfig)) >= 15


def test_train_command(tmp_path, capsys, monkeypatch):
    from semsynth.cli import main

    monkeypatch.setenv("SEMSYNTH_CACHE", str(tmp_path / "cache"))
    args = ["train", "--out", str(tmp_path / "run"), "--epochs", "1", "--points", "32", "--width", "0.125",
            "--train-per-class", "2", "--val-per-class", "1", "--test-per-class", "1", "--batch-size", "4",
            "--clutter-train", "2", "--clutter-val", "1", "--clutter-test", "2"]
    assert main(args + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["epochs_done"] == 1 and set(out["test"]) == {"all", "whole", "partial", "clutter"}
    assert 0.0 <= out["test"]["clutter"]["rejected"] <= 1.0
    assert (tmp_path / "run" / "metrics.json").exists()
    assert main(["train", "--out", str(tmp_path / "r2"), "--data", "modelnet"]) == 2  # PATH missing
    assert main(["train", "--out", str(tmp_path / "r3"), "--data", "modelnet", str(tmp_path / "nowhere")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2


def test_folded_forward_is_the_folded_model():
    """FoldedForward: the folded network's layers called directly give its very logits."""
    from semsynth.learning.pointnet import FoldedForward, PointNet, fold_batchnorm

    torch.manual_seed(0)
    net = PointNet(n_classes=14, width=0.25, n_size=4)
    for m in net.modules():  # batch norms with statistics of their own, so folding changes weights
        if isinstance(m, torch.nn.BatchNorm1d):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    folded = fold_batchnorm(net)
    fast = FoldedForward(folded)
    for b in (1, 3, 9, 18):
        x = torch.randn(b, 384, 3) / 3
        size = torch.rand(b, 4)
        with torch.inference_mode():
            assert torch.equal(fast(x, size), folded(x, size)[0])
            assert torch.equal(fast(x), folded(x)[0])
    with pytest.raises(ValueError):
        FoldedForward(net.eval())  # batch norms not folded

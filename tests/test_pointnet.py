"""PointNet: shapes, T-Net start, BN folding, regulariser, width; the training loop with
checkpoints, resume and metrics (a tiny model for a few steps)."""

import json

import numpy as np
import pytest
import torch

from semsynth.errors import InputError
from semsynth.pointnet import PointNet, feature_transform_regularizer, fold_batchnorm, n_parameters, normalize
from semsynth.train import TrainConfig, augment, class_report, train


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


def test_class_report():
    rep = class_report(np.array([0, 0, 1, 1]), np.array([0, 1, 1, 1]), ("a", "b"))
    assert rep["accuracy"] == 0.75 and rep["per_class"]["a"]["recall"] == 0.5
    assert rep["per_class"]["b"]["precision"] == pytest.approx(2 / 3) and rep["confusion"] == [[1, 1], [0, 2]]


@pytest.fixture(scope="module")
def tiny_cfg(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    return dict(out_dir=str(root / "run"), epochs=2, points=64, width=0.125, train_per_class=4, val_per_class=2,
                test_per_class=2, partial_per_mesh=1, cache_dir=str(root / "cache"), progress=False, threads=1,
                batch_size=8)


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
    # resume: two more epochs continue the history instead of starting over
    res2 = train(TrainConfig(**{**tiny_cfg, "epochs": 4, "resume": True}))
    log = [json.loads(ln) for ln in (out / "train_log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == [1, 2, 3, 4]
    assert res2.epochs_done == 4 and len(res2.metrics["history"]) == 4


def test_train_semantic_classes(tiny_cfg, tmp_path):
    res = train(TrainConfig(**{**tiny_cfg, "out_dir": str(tmp_path / "sem"), "classes": "semantic", "epochs": 1}))
    assert "fine" not in res.metrics["test"]["whole"]
    assert len(res.metrics["test"]["whole"]["semantic"]["labels"]) == 6


def test_train_bad_config(tmp_path):
    with pytest.raises(InputError):
        train(TrainConfig(out_dir=str(tmp_path), classes="coarse"))
    with pytest.raises(InputError):
        train(TrainConfig(out_dir=str(tmp_path), data="shapenet"))


def test_train_command(tmp_path, capsys, monkeypatch):
    from semsynth.cli import main

    monkeypatch.setenv("SEMSYNTH_CACHE", str(tmp_path / "cache"))
    args = ["train", "--out", str(tmp_path / "run"), "--epochs", "1", "--points", "32", "--width", "0.125",
            "--train-per-class", "2", "--val-per-class", "1", "--test-per-class", "1", "--batch-size", "4"]
    assert main(args + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["epochs_done"] == 1 and set(out["test"]) == {"all", "whole", "partial"}
    assert (tmp_path / "run" / "metrics.json").exists()
    assert main(["train", "--out", str(tmp_path / "r2"), "--data", "modelnet"]) == 2  # PATH missing
    assert main(["train", "--out", str(tmp_path / "r3"), "--data", "modelnet", str(tmp_path / "nowhere")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2

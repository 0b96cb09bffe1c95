"""Train the segment classifier: the training loop, its loss and augmentation, checkpoints.

The data come from :mod:`semsynth.learning.dataset` (procedural furniture and clutter, or
ModelNet via :mod:`semsynth.learning.modelnet`), the validation and test reports from
:mod:`semsynth.learning.evaluate`, the confusion images from :mod:`semsynth.learning.report`.
Clutter samples (label :data:`~semsynth.learning.dataset.CLUTTER`) are trained towards the
uniform distribution ("outlier exposure", Hendrycks et al. 2019), so the network learns to
give no class a high probability for what is not furniture -- or, with ``other=True``
(issue #11), towards an explicit 15th output, ``other``, together with the segments of
rendered rooms (:mod:`semsynth.learning.room_segments`: what the pipeline really hands the
classifier, walls, doors and people included). Without the other output, room segments may
still join training (``room_other="uniform"``): their furniture by its class, their
structure and clutter as outliers towards the uniform distribution, as the shipped model's
clutter meshes are, so the network keeps its 14 outputs and the pipeline its threshold.
With room segments, the model is selected on the mean of the validation clouds' and the
validation rooms' score (held-out room styles and furniture styles): their semantic
accuracy (or mean per-class recall) with the other output, and without it the mean of
"furniture labelled right at the threshold" and "structure and clutter left under it";
the test rooms are only reported.

The loop is plain PyTorch on the CPU: Adam, cosine learning rate, the paper's
augmentation (random yaw, jitter sigma 0.01 clipped at 0.05) plus anisotropic scaling,
a small tilt and point drop-out. The size features (:func:`semsynth.learning.pointnet.size_features`)
are measured on the metric cloud (each sample's normalisation radius is stored with it),
jittered by a few per cent and dropped for a tenth of the samples. ``last.pt`` is written
after every epoch (and on Ctrl-C) with the optimiser state and the data-order RNG, so ``resume=True`` continues where it
stopped; ``best.pt`` holds the model with the best validation accuracy.
"""

from __future__ import annotations

import io
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from semsynth.classes import FINE_CLASSES, NETWORK_CLASSES
from semsynth.errors import InputError
from semsynth.io import fileio
from semsynth.learning import shapes
from semsynth.learning.dataset import (
    CLUTTER,
    STORE_POINTS,
    Dataset,
    batch_points,
    batch_sizes,
    load_or_make,
    source_hash,
)
from semsynth.learning.evaluate import OTHER_FINE, SEM_INDEX, SEM_INDEX_OTHER, evaluate, semantic_matrix
from semsynth.learning.modelnet import load_modelnet_split
from semsynth.learning.pointnet import SIZE_FEATURES, PointNet, feature_transform_regularizer, load_widened
from semsynth.learning.report import save_confusion_pngs
from semsynth.learning.shapes import clutter

REG_WEIGHT = 1e-3  # feature-transform regulariser weight (PointNet paper, issue #3)
OE_WEIGHT = 0.5  # default weight of the outlier-exposure loss (Hendrycks et al., ICLR 2019: lambda = 0.5)


@dataclass
class TrainConfig:
    out_dir: str
    classes: str = "fine"  # "fine": 14 outputs (semantic = sum of its fine classes), or "semantic": 6
    data: str = "procedural"  # or "modelnet"
    data_path: str | None = None
    epochs: int = 12
    points: int = 384  # chosen by measurement (benchmarks/classify.py) and by the CPU time to train
    width: float = 0.25  # chosen by measurement: about 0.5 ms/segment folded, see docs/MODEL_CARD.md
    tnet_points: int | None = 128
    batch_size: int = 32
    lr: float = 1e-3  # Adam, PointNet paper
    seed: int = 0
    train_per_class: int = 1200
    val_per_class: int = 40
    test_per_class: int = 80
    partial_per_mesh: int = 3  # single-view scans per mesh: the pipeline only ever sees those
    size_features: bool = True  # give the head the segment's metric size (see semsynth.learning.pointnet)
    clutter_train: int = 1500  # clutter meshes in training (about 8 % of the samples, like a frame's share)
    clutter_val: int = 100
    clutter_test: int = 200  # of the held-out clutter kinds only
    oe_weight: float = OE_WEIGHT
    cache_dir: str | None = None
    resume: bool = False
    init_from: str | None = None  # warm start: model weights of a checkpoint, fresh optimiser and schedule
    threads: int = 1  # measured here: 2 threads on 2 shared, busy cores ran 10x slower (spin-waits)
    max_minutes: float | None = None
    progress: bool = True
    workers: int = 1
    other: bool = False  # the explicit other output (15 fine outputs): clutter is trained as "other"
    room_train: int = 0  # rendered rooms whose segments join the training set (0: none)
    room_val: int = 0
    room_test: int = 0
    # Class-balanced sampling (issue #11): each (class, kind) group of the training set is drawn
    # in proportion to n ** (1 - balance), n its size (0: as stored; 1: every group alike;
    # 0.5: the square root, so 7,000 `other` segments do not drown 100 toilets). Draws with
    # replacement, as many per epoch as the set holds.
    balance: float = 0.0
    # What the validation rooms add to model selection: "accuracy" (most segments are
    # `other`, so it rewards saying `other`) or "balanced" (the mean recall of the semantic
    # classes present: furniture counts as much as walls).
    room_select: str = "accuracy"
    # Room segments without the other output: "uniform" trains their structure and clutter
    # towards the uniform distribution (outlier exposure, like the clutter meshes), "drop"
    # leaves them out (only the rooms' furniture joins); None refuses room segments unless
    # other=True.
    room_other: str | None = None


# -- augmentation (batched, torch) ---------------------------------------------------------

def augment(x: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Random yaw about +z, tilt up to 3 degrees (floor-plane error), anisotropic scale
    0.8-1.25 (then back into the unit sphere), mirroring, jitter sigma 0.01 clipped at 0.05 (paper)."""
    b = x.shape[0]
    yaw = torch.rand(b, generator=gen) * 2 * math.pi
    c, s = torch.cos(yaw), torch.sin(yaw)
    rz = torch.zeros(b, 3, 3)
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1
    tilt = (torch.rand(b, generator=gen) * 2 - 1) * math.radians(3)
    ct, st = torch.cos(tilt), torch.sin(tilt)
    rx = torch.zeros(b, 3, 3)
    rx[:, 0, 0], rx[:, 1, 1], rx[:, 1, 2], rx[:, 2, 1], rx[:, 2, 2] = 1, ct, -st, st, ct
    scale = 0.8 + torch.rand(b, 1, 3, generator=gen) * 0.45
    # mirror half of the samples: furniture is furniture in a mirror, and callers that swap
    # two axes (a reflection) get the same answers
    scale[:, 0, 0] *= torch.where(torch.rand(b, generator=gen) < 0.5, -1.0, 1.0)
    x = torch.bmm(x, (rz @ rx).transpose(1, 2)) * scale
    x = x - x.mean(dim=1, keepdim=True)
    x = x / x.norm(dim=2).amax(dim=1).clamp_min(1e-6)[:, None, None]
    noise = (torch.randn(x.shape, generator=gen) * 0.01).clamp(-0.05, 0.05)
    return x + noise


def loss_fn(logits: torch.Tensor, t_feat: torch.Tensor | None, y: torch.Tensor, classes: str,
            oe_weight: float = OE_WEIGHT) -> torch.Tensor:
    """Fine cross-entropy plus the semantic one (log of the summed fine probabilities):
    the semantic label is what the pins show, so its probability is trained directly.
    Clutter samples (``y == CLUTTER``) get the cross-entropy to the uniform distribution
    instead, at both levels; each counts ``oe_weight`` times a furniture sample (a mean over
    the whole batch, so a batch with few clutter samples is not dominated by them)."""
    logp = F.log_softmax(logits, dim=1)
    known = y != CLUTTER
    yk = y[known]
    if classes == "fine":
        n_out = logits.shape[1]
        index = SEM_INDEX_OTHER if n_out > len(FINE_CLASSES) else SEM_INDEX
        sem_logp = torch.logsumexp(logp[:, :, None] + torch.log(semantic_matrix(n_out)[None] + 1e-12), dim=1)
        total = F.nll_loss(logp[known], yk, reduction="sum") + F.nll_loss(sem_logp[known], index[yk], reduction="sum")
        total = total + oe_weight * -(logp[~known].mean(1).sum() + sem_logp[~known].mean(1).sum())
    else:
        total = F.nll_loss(logp[known], yk, reduction="sum") + oe_weight * -logp[~known].mean(1).sum()
    loss = total / len(y)
    if t_feat is not None:
        loss = loss + REG_WEIGHT * feature_transform_regularizer(t_feat)
    return loss


def _room_sets(cfg: TrainConfig) -> tuple[Dataset | None, Dataset | None, Dataset | None]:
    """Room-segment sets (train, val, test), None where not asked for; with
    ``room_other="uniform"`` their `other` segments are outliers (label CLUTTER)."""
    from semsynth.learning.room_segments import load_or_build

    out = []
    for split, n in (("train", cfg.room_train), ("val", cfg.room_val), ("test", cfg.room_test)):
        ds = load_or_build(split, n, cfg.seed, cfg.cache_dir, cfg.progress).to_dataset() if n else None
        if ds is not None and cfg.room_other is not None:  # "uniform" or "drop": outliers
            ds = Dataset(ds.points, np.where(ds.fine == OTHER_FINE, CLUTTER, ds.fine), ds.kind, ds.styles, ds.scale)
            if cfg.room_other == "drop" and split == "train":
                ds = ds.subset(ds.fine != CLUTTER)  # validation keeps them: what is drawn on them counts
        out.append(ds)
    return tuple(out)


def _without_val_styles(ds: Dataset) -> Dataset:
    """The training clouds minus the furniture styles the room validation set holds out
    (semsynth.sim.rooms.furniture_styles), so validation asks for styles never trained on here."""
    from semsynth.sim.rooms import furniture_styles

    val = {(i, s) for i, c in enumerate(FINE_CLASSES) for s in furniture_styles(c, "val")}
    keep = np.array([(int(f), s) not in val for f, s in zip(ds.fine, ds.styles, strict=True)])
    return ds.subset(keep)


def balanced_weights(y: np.ndarray, kind: np.ndarray, balance: float) -> np.ndarray:
    """Sampling probabilities for :attr:`TrainConfig.balance`: a sample of a (class, kind)
    group of n samples gets n ** -balance (normalised), so the group's share goes as
    n ** (1 - balance)."""
    groups = np.asarray(y, np.int64) * 8 + np.asarray(kind, np.int64)
    _, inv, counts = np.unique(groups, return_inverse=True, return_counts=True)
    w = counts[inv].astype(np.float64) ** -balance
    return w / w.sum()


def _datasets(cfg: TrainConfig) -> tuple[Dataset, Dataset, Dataset]:
    if cfg.data == "procedural":
        args = (cfg.partial_per_mesh, cfg.seed, cfg.cache_dir, cfg.workers, cfg.progress)
        sets = []
        for split, n, n_clutter in (("train", cfg.train_per_class, cfg.clutter_train),
                                    ("val", cfg.val_per_class, cfg.clutter_val),
                                    ("test", cfg.test_per_class, cfg.clutter_test)):
            ds = load_or_make(split, n, *args)
            if n_clutter:
                ds = ds + load_or_make(split, 0, *args, clutter_meshes=n_clutter)
            sets.append(ds)
        return tuple(sets)
    if cfg.data == "modelnet":
        if not cfg.data_path:
            raise InputError("--data modelnet needs the ModelNet folder")
        train = load_modelnet_split(cfg.data_path, "train", STORE_POINTS, seed=cfg.seed, progress=cfg.progress)
        test = load_modelnet_split(cfg.data_path, "test", STORE_POINTS, seed=cfg.seed, progress=cfg.progress)
        # validation: a fixed tenth of the training files (ModelNet has no validation split)
        rng = np.random.default_rng(cfg.seed)
        is_val = rng.random(len(train)) < 0.1
        return train.subset(~is_val), train.subset(is_val), test
    raise InputError(f"unknown data source {cfg.data!r} (procedural or modelnet)")


@dataclass
class TrainResult:
    out_dir: Path
    epochs_done: int
    best_val_accuracy: float
    metrics: dict
    samples_per_s: float
    epoch_s: float


def train(cfg: TrainConfig) -> TrainResult:
    """Train (or resume) a classifier into ``cfg.out_dir``: last.pt, best.pt, metrics.json,
    confusion_*.png, train_log.jsonl."""
    if cfg.classes not in ("fine", "semantic"):
        raise InputError(f"--classes must be fine or semantic, got {cfg.classes!r}")
    if cfg.epochs < 1 or cfg.points < 16 or cfg.batch_size < 2:
        raise InputError("epochs >= 1, points >= 16 and batch size >= 2 are needed")
    out = fileio.ensure_dir(cfg.out_dir)
    torch.set_num_threads(max(1, cfg.threads))
    torch.manual_seed(cfg.seed)
    train_ds, val_ds, test_ds = _datasets(cfg)
    room_train, room_val, room_test = _room_sets(cfg)
    if room_train is not None:
        train_ds = _without_val_styles(train_ds) + room_train
    if len(train_ds) < cfg.batch_size:
        raise InputError(f"only {len(train_ds)} training samples for a batch of {cfg.batch_size}")
    if cfg.room_select not in ("accuracy", "balanced"):
        raise InputError(f"room_select must be accuracy or balanced, got {cfg.room_select!r}")
    if cfg.other and cfg.classes != "fine":
        raise InputError("the other class needs --classes fine")
    if cfg.room_other not in (None, "uniform", "drop"):
        raise InputError(f"room_other must be None, 'uniform' or 'drop', got {cfg.room_other!r}")
    if cfg.other and cfg.room_other:
        raise InputError("room_other is for models without the other output")
    rooms = any(r is not None for r in (room_train, room_val, room_test))
    if not cfg.other and ((rooms and cfg.room_other is None) or (train_ds.fine == OTHER_FINE).any()):
        raise InputError("room segments hold 'other' samples: train them with other=True or room_other='uniform'")
    n_out = (len(FINE_CLASSES) + int(cfg.other)) if cfg.classes == "fine" else len(NETWORK_CLASSES)
    y_all = train_ds.fine if cfg.classes == "fine" else np.where(
        train_ds.fine == CLUTTER, CLUTTER, SEM_INDEX[torch.from_numpy(np.maximum(train_ds.fine, 0))].numpy())
    if cfg.other:
        y_all = np.where(y_all == CLUTTER, OTHER_FINE, y_all)  # clutter is "other", not uniform
    model = PointNet(n_out, cfg.width, tnet_points=cfg.tnet_points,
                     n_size=SIZE_FEATURES if cfg.size_features and train_ds.scale is not None else 0)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    steps_per_epoch = len(train_ds) // cfg.batch_size
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.epochs * steps_per_epoch, eta_min=cfg.lr * 0.01)
    gen = torch.Generator().manual_seed(cfg.seed)
    draw = torch.from_numpy(balanced_weights(y_all, train_ds.kind, cfg.balance)) if cfg.balance else None
    start_epoch, best, history = 0, -1.0, []
    last = out / "last.pt"
    if cfg.init_from and not (cfg.resume and last.exists()):
        init = torch.load(cfg.init_from, map_location="cpu", weights_only=True)
        load_widened(model, {k: v.float() for k, v in init["model"].items()})
    if cfg.resume and last.exists():
        ck = torch.load(last, weights_only=True)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        # resuming with more epochs stretches the rest of the cosine to the new end
        # (the recursive cosine continues from the current rate and reaches eta_min there)
        sched.T_max = cfg.epochs * steps_per_epoch
        gen.set_state(ck["gen"])
        start_epoch, best, history = ck["epoch"], ck["best"], ck["history"]
    # plain strings, not enum members: checkpoints must load with torch.load(weights_only=True)
    from semsynth.classes import OUTPUT_FINE

    names = (OUTPUT_FINE if cfg.other else FINE_CLASSES) if cfg.classes == "fine" else NETWORK_CLASSES
    meta = dict(config=asdict(cfg), classes=[str(c) for c in names], model=model.config,
                held_out_styles={str(k): list(v) for k, v in shapes.HELD_OUT.items()}, generator=source_hash(),
                clutter_held_out=list(clutter.HELD_OUT_KINDS), clutter_generator=source_hash(True))

    def checkpoint(epoch: int) -> None:
        buf = {"model": model.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
               "gen": gen.get_state(), "epoch": epoch, "best": best, "history": history, "meta": meta}
        _torch_save(buf, last)

    t_start = time.time()
    epoch = start_epoch
    try:
        for epoch in range(start_epoch, cfg.epochs):
            model.train()
            perm = (torch.randperm(len(train_ds), generator=gen) if draw is None else
                    torch.multinomial(draw, len(train_ds), replacement=True, generator=gen)).numpy()
            t0, seen, loss_sum = time.time(), 0, 0.0
            bar = tqdm(range(steps_per_epoch), disable=not cfg.progress, desc=f"epoch {epoch + 1}/{cfg.epochs}",
                       leave=False)
            for step in bar:
                idx = np.sort(perm[step * cfg.batch_size:(step + 1) * cfg.batch_size])
                x = batch_points(train_ds.points, idx, cfg.points, gen, dropout=True)
                size = batch_sizes(x, train_ds.scale, idx, gen) if model.n_size else None
                x = augment(x, gen)
                y = torch.from_numpy(y_all[idx])
                logits, t_feat = model(x, size)
                loss = loss_fn(logits, t_feat, y, cfg.classes, cfg.oe_weight)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
                seen += len(idx)
                loss_sum += float(loss.detach()) * len(idx)
                if step % 20 == 0:
                    bar.set_postfix(loss=f"{loss_sum / seen:.3f}")
            epoch_s = time.time() - t0
            val = evaluate(model, val_ds, cfg.points, cfg.classes)
            val_acc = val["all"]["semantic"]["accuracy"]
            rec = dict(epoch=epoch + 1, loss=loss_sum / max(seen, 1), val_semantic=val_acc,
                       val_fine=val["all"].get("fine", {}).get("accuracy"), epoch_s=epoch_s,
                       samples_per_s=seen / max(epoch_s, 1e-9), lr=sched.get_last_lr()[0])
            if room_val is not None:
                rep = evaluate(model, room_val, cfg.points, cfg.classes)
                rv = rep["all"]["semantic"]
                recalls = [c["recall"] for c in rv["per_class"].values() if c["recall"] is not None]
                balanced = float(np.mean(recalls)) if recalls else 0.0
                rec.update(val_cloud_semantic=val_acc, val_room_semantic=rv["accuracy"], val_room_balanced=balanced,
                           val_room_labelled_correctly=rv.get("labelled_correctly"),
                           val_room_labelled_wrongly=rv.get("labelled_wrongly"))
                if cfg.room_other in ("uniform", "drop"):
                    # outliers: what the pipeline draws, furniture right against clutter left undrawn
                    rejected = rep.get("clutter", {}).get("rejected", 1.0)
                    room_score = 0.5 * (rv["labelled_correctly"] + rejected)
                    rec["val_room_clutter_rejected"] = rejected
                else:
                    room_score = balanced if cfg.room_select == "balanced" else rv["accuracy"]
                val_acc = 0.5 * (val_acc + room_score)  # selection: clouds and rooms alike
                rec["val_semantic"] = val_acc
            history.append(rec)
            with open(out / "train_log.jsonl", "a") as fh:
                fh.write(json.dumps(rec) + "\n")
            if val_acc > best:
                best = val_acc
                _torch_save({"model": model.state_dict(), "meta": {**meta, "epoch": epoch + 1,
                                                                    "val_semantic": val_acc}}, out / "best.pt")
            checkpoint(epoch + 1)
            if cfg.max_minutes is not None and (time.time() - t_start) / 60 > cfg.max_minutes:
                epoch += 1
                break
        else:
            epoch = cfg.epochs
    except KeyboardInterrupt:
        checkpoint(epoch)
        raise
    # final report on the best model (selected on validation), test set reported only
    ck = torch.load(out / "best.pt", weights_only=True)
    model.load_state_dict(ck["model"])
    metrics = dict(meta=ck["meta"], history=history, n_train=len(train_ds), n_val=len(val_ds), n_test=len(test_ds),
                   val=evaluate(model, val_ds, cfg.points, cfg.classes),
                   test=evaluate(model, test_ds, cfg.points, cfg.classes))
    if room_val is not None:
        metrics["val_rooms"] = evaluate(model, room_val, cfg.points, cfg.classes)
    if room_test is not None:
        metrics["test_rooms"] = evaluate(model, room_test, cfg.points, cfg.classes)
    fileio.write_json(out / "metrics.json", metrics)
    save_confusion_pngs(metrics["test"], out)
    sps = float(np.mean([h["samples_per_s"] for h in history])) if history else 0.0
    eps = float(np.mean([h["epoch_s"] for h in history])) if history else 0.0
    return TrainResult(out, epoch, best, metrics, sps, eps)


def _torch_save(obj: dict, path: Path) -> None:
    buf = io.BytesIO()
    torch.save(obj, buf)
    fileio.write_bytes(path, buf.getvalue())

"""``semsynth train --out DIR``: train the segment classifier (procedural data or ModelNet)."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    from semsynth.cli import emit_json
    from semsynth.errors import InputError
    from semsynth.learning.train import TrainConfig, train

    data = args.data[0]
    path = args.data[1] if len(args.data) > 1 else None
    if len(args.data) > 2 or (data == "procedural" and path) or (data == "modelnet" and not path):
        raise InputError("--data takes 'procedural' or 'modelnet PATH'")
    cfg = TrainConfig(out_dir=args.out, classes=args.classes, data=data, data_path=path, epochs=args.epochs,
                      points=args.points, width=args.width, batch_size=args.batch_size, seed=args.seed,
                      train_per_class=args.train_per_class, resume=args.resume, threads=args.threads,
                      init_from=args.init_from, val_per_class=args.val_per_class, test_per_class=args.test_per_class,
                      max_minutes=args.max_minutes, progress=not args.json, cache_dir=args.cache_dir,
                      lr=args.lr, partial_per_mesh=args.partial_per_mesh, size_features=not args.no_size_features,
                      clutter_train=args.clutter_train, clutter_val=args.clutter_val, clutter_test=args.clutter_test,
                      oe_weight=args.oe_weight, other=args.other, room_train=args.room_train,
                      room_val=args.room_val, room_test=args.room_test, balance=args.balance,
                      room_select=args.room_select, room_other=args.room_other)
    res = train(cfg)
    test = res.metrics["test"]
    summary = {
        "out_dir": str(res.out_dir), "epochs_done": res.epochs_done, "best_val_semantic": res.best_val_accuracy,
        "samples_per_s": res.samples_per_s, "epoch_s": res.epoch_s,
        "test": {kind: {lvl: rep["accuracy"] for lvl, rep in test[kind].items()} for kind in test if kind != "clutter"},
    }
    if "clutter" in test:
        summary["test"]["clutter"] = {"rejected": test["clutter"]["rejected"]}
    if args.json:
        emit_json(summary)
    else:
        print(f"trained {res.epochs_done} epochs ({res.samples_per_s:.0f} samples/s, {res.epoch_s:.0f} s/epoch); "
              f"best validation semantic accuracy {res.best_val_accuracy:.3f}")
        for kind, levels in summary["test"].items():
            print(f"held-out test {kind}: " + ", ".join(f"{k} {v:.3f}" for k, v in levels.items()))
        print(f"wrote best.pt, last.pt, metrics.json and confusion PNGs to {res.out_dir}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("train", help="train the PointNet segment classifier")
    p.add_argument("--out", required=True, help="output folder (checkpoints, metrics.json, confusion PNGs)")
    p.add_argument("--classes", choices=("fine", "semantic"), default="fine",
                   help="fine: 14 ModelNet40-named classes (semantic derived); semantic: 6 classes")
    p.add_argument("--data", nargs="+", default=["procedural"], metavar="SOURCE",
                   help="'procedural' (default, generated here) or 'modelnet PATH' (<class>/{train,test}/*.off)")
    p.add_argument("--epochs", type=int, default=12)
    p.add_argument("--points", type=int, default=384, help="points per cloud (default 384)")
    p.add_argument("--width", type=float, default=0.25, help="layer width multiplier (1 = the paper's PointNet)")
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate, cosine-annealed (default 1e-3)")
    p.add_argument("--partial-per-mesh", type=int, default=3, help="single-view scans per procedural mesh")
    p.add_argument("--clutter-train", type=int, default=1500,
                   help="clutter meshes (people, lamps, walls, ...) trained towards 'no class' (0: none)")
    p.add_argument("--clutter-val", type=int, default=100, help="clutter meshes in validation")
    p.add_argument("--clutter-test", type=int, default=200, help="clutter meshes of the held-out kinds in the test")
    p.add_argument("--oe-weight", type=float, default=0.5,
                   help="weight of a clutter sample's loss (towards uniform) against a furniture sample's")
    p.add_argument("--other", action="store_true",
                   help="an explicit 15th output 'other' (structure, clutter) instead of training clutter to uniform")
    p.add_argument("--room-train", type=int, default=0,
                   help="rendered rooms whose pipeline segments join training (needs --other or --room-other; 0: none)")
    p.add_argument("--room-val", type=int, default=0, help="rendered rooms of held-out styles for validation")
    p.add_argument("--room-test", type=int, default=0, help="rendered rooms of held-out styles for the test")
    p.add_argument("--balance", type=float, default=0.0,
                   help="class-balanced sampling: each (class, kind) group drawn as n ** (1 - BALANCE) "
                        "(0: as stored; 0.5: square root)")
    p.add_argument("--room-other", choices=("uniform", "drop"), default=None,
                   help="without --other: train the rooms' structure and clutter segments towards the uniform "
                        "distribution (outlier exposure) or leave them out (drop); furniture segments by their class")
    p.add_argument("--room-select", choices=("accuracy", "balanced"), default="accuracy",
                   help="model selection on the validation rooms: accuracy or the mean per-class recall")
    p.add_argument("--no-size-features", action="store_true",
                   help="shape only: do not give the network the segment's size in metres")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--train-per-class", type=int, default=1200, help="procedural training meshes per class")
    p.add_argument("--val-per-class", type=int, default=40, help="validation meshes per class (training styles)")
    p.add_argument("--test-per-class", type=int, default=80, help="test meshes per class (held-out styles)")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (1: fastest on busy shared cores)")
    p.add_argument("--init-from", default=None, help="warm start from the model of this checkpoint")
    p.add_argument("--max-minutes", type=float, default=None, help="stop after the epoch that passes this")
    p.add_argument("--cache-dir", default=None, help="procedural data cache (default ~/.cache/semsynth)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    p.add_argument("--json", action="store_true", help="print machine-readable results (no progress bar)")
    p.set_defaults(func=run)

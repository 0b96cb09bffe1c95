"""Calibration of the classifier's probabilities on validation segments of rendered rooms.

    OMP_NUM_THREADS=1 python benchmarks/calibrate.py [--rooms 90] [--seed 940000] [--weights PT] [--markdown]

The segments are what the pipeline really produces: procedural rooms (held-out furniture
styles, stairs up and down, the Kinect v1, Kinect v2 and RealSense sensor models) through
the project's own ground detection, segmentation and merge; each segment's truth is its
majority instance (at least half its pixels), furniture and stairs only (walls and floor
pieces have no class the network knows). The seeds (940000 on) are neither the
evaluation's (910000, benchmarks/real_frames.py) nor those the thresholds were developed
on (920000).

Temperature scaling of the semantic probabilities: p_T(c) ~ p(c)^(1/T), the temperature
applied to the log of the view-averaged probabilities (the classifier averages softmax
outputs over its test-time views), fitted by the negative log-likelihood of the true
class. Reported: ECE (15 equal-width bins) and the reliability diagram before and after,
and for each threshold the share of segments labelled and the share of drawn labels that
are wrong.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

BINS = 15


def collect(n_rooms: int, seed0: int, weights: Path | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(n, classes) semantic probabilities, (n,) true class index, class names; ``weights``:
    a classifier to measure instead of the shipped one."""
    from real_frames import rendered_rooms

    from semsynth.classes import NETWORK_CLASSES
    from semsynth.pipeline import Pipeline

    classes = [str(c) for c in NETWORK_CLASSES]
    probs, truth = [], []
    pipes: dict[str, Pipeline] = {}
    clf = "default"
    if weights is not None:
        from semsynth.learning.classify import load

        clf = load(weights)
    for _name, sensor, cam, frame, spec in rendered_rooms(n_rooms, seed0):
        pipe = pipes.setdefault(sensor, Pipeline(camera=cam, classifier=clf))
        res = pipe.run(frame.depth)
        if not res.segments:
            continue
        preds = pipe.classifier.predict_batch([s.points for s in res.segments], frame="ground")
        for s, p in zip(res.segments, preds, strict=True):
            inst = frame.instance[res.segmentation.labels == s.id]
            ids, c = np.unique(inst, return_counts=True)
            k = int(ids[c.argmax()])
            if k < 0 or c.max() < 0.5 * inst.size:
                continue
            obj = spec.objects[k]
            sem = "stairs" if obj.kind in ("stairs_up", "stairs_down") else (None if obj.semantic is None else str(obj.semantic))
            if sem not in classes:
                continue  # walls, boxes: no class of the network's
            probs.append([p.probs[c_] for c_ in NETWORK_CLASSES])
            truth.append(classes.index(sem))
    return np.asarray(probs, dtype=np.float64), np.asarray(truth, dtype=np.int64), classes


def scale(probs: np.ndarray, temperature: float) -> np.ndarray:
    logp = np.log(np.clip(probs, 1e-12, 1.0)) / temperature
    logp -= logp.max(axis=1, keepdims=True)
    e = np.exp(logp)
    return e / e.sum(axis=1, keepdims=True)


def nll(probs: np.ndarray, truth: np.ndarray) -> float:
    return float(-np.mean(np.log(np.clip(probs[np.arange(len(truth)), truth], 1e-12, 1.0))))


def fit_temperature(probs: np.ndarray, truth: np.ndarray) -> float:
    grid = np.exp(np.linspace(np.log(0.2), np.log(5.0), 161))
    return float(grid[int(np.argmin([nll(scale(probs, t), truth) for t in grid]))])


def reliability(probs: np.ndarray, truth: np.ndarray) -> tuple[float, list[dict]]:
    conf = probs.max(axis=1)
    right = probs.argmax(axis=1) == truth
    edges = np.linspace(0.0, 1.0, BINS + 1)
    rows, ece = [], 0.0
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sel = (conf > lo) & (conf <= hi)
        if not sel.any():
            continue
        acc, mc = float(right[sel].mean()), float(conf[sel].mean())
        ece += sel.mean() * abs(acc - mc)
        rows.append({"bin": f"{lo:.2f}-{hi:.2f}", "n": int(sel.sum()), "confidence": mc, "accuracy": acc})
    return float(ece), rows


def thresholds(probs: np.ndarray, truth: np.ndarray) -> list[dict]:
    conf = probs.max(axis=1)
    right = probs.argmax(axis=1) == truth
    out = []
    for th in (0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95):
        drawn = conf >= th
        out.append({"threshold": th, "labelled": float(drawn.mean()),
                    "wrong_of_drawn": float((~right[drawn]).mean()) if drawn.any() else 0.0})
    return out


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rooms", type=int, default=90)
    ap.add_argument("--seed", type=int, default=940_000)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--weights", type=Path, help="classifier weights or a training checkpoint (default: the shipped ones)")
    args = ap.parse_args(argv)
    probs, truth, classes = collect(args.rooms, args.seed, args.weights)
    # fit on the first half of the segments, measure on the second (no fit on what is scored)
    half = len(truth) // 2
    t = fit_temperature(probs[:half], truth[:half])
    res = {"segments": len(truth), "fit_on": half, "temperature": t, "classes": classes}
    for name, p in (("raw", probs[half:]), ("calibrated", scale(probs[half:], t))):
        ece, rows = reliability(p, truth[half:])
        res[name] = {"ece": ece, "nll": nll(p, truth[half:]), "accuracy": float((p.argmax(1) == truth[half:]).mean()),
                     "reliability": rows, "thresholds": thresholds(p, truth[half:])}
    print(f"{len(truth)} validation segments ({args.rooms} rendered rooms from seed {args.seed}); "
          f"temperature fitted on {half}: T = {t:.2f}; scored on the other {len(truth) - half}")
    for name in ("raw", "calibrated"):
        r = res[name]
        print(f"\n{name}: ECE {r['ece']:.3f}, NLL {r['nll']:.3f}, accuracy {r['accuracy']:.3f}")
        if args.markdown:
            print("\n| confidence bin | segments | mean confidence | accuracy |\n|---|---|---|---|")
            for row in r["reliability"]:
                print(f"| {row['bin']} | {row['n']} | {row['confidence']:.2f} | {row['accuracy']:.2f} |")
            print("\n| threshold | labelled | wrong of drawn |\n|---|---|---|")
            for row in r["thresholds"]:
                print(f"| {row['threshold']:.2f} | {100 * row['labelled']:.0f} % | {100 * row['wrong_of_drawn']:.1f} % |")
        else:
            for row in r["reliability"]:
                print(f"  {row['bin']}: n {row['n']:4d}  conf {row['confidence']:.2f}  acc {row['accuracy']:.2f}")
            for row in r["thresholds"]:
                print(f"  threshold {row['threshold']:.2f}: labelled {100 * row['labelled']:.0f} %, "
                      f"wrong of drawn {100 * row['wrong_of_drawn']:.1f} %")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

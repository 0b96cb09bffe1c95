"""Per-class probability thresholds for the shipped network, chosen on validation segments.

    OMP_NUM_THREADS=1 python benchmarks/class_thresholds.py [--val 800] [--scenes-val 500] [--max-wrong 0.05] [--json OUT]

Issue #11 item 4 offers per-class thresholds beside temperature scaling. The data are the
validation segments of benchmarks/fusion_head.py (the same collection and cache: the "val"
split of semsynth.learning.room_segments' rooms, with doors, people, boxes, curtains and
clutter, and the val scenes of benchmarks/real_frames.py's generator, both in validation
furniture styles; the held-out evaluation rooms and the real frames are not used). Each
object is scored by its largest segment, as benchmarks/real_frames.py does: right when the
label drawn is its class, wrong when it is another one, and a furniture label on a
structure or clutter object (``other``) is wrong. Stairs keep the pipeline's own verdict
(treads decide them); every other class is drawn when the network's probability for its
best class reaches that class's threshold.

Reported: one threshold for all classes (0.5-0.95), and per-class thresholds found by
coordinate ascent (each class over 0.5-0.99, three rounds) maximising the share of
furniture objects labelled right subject to at most ``--max-wrong`` of the drawn labels
being wrong.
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

GRID = (0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 0.99)
SINGLE = (0.5, 0.6, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95)


def objects_of(data: dict[str, np.ndarray]) -> np.ndarray:
    """Index of each object's largest segment ((room, instance) pairs; rooms already unique
    across the joined sets, see fusion_head.join)."""
    best: dict[tuple[int, int], int] = {}
    for j in range(len(data["truth"])):
        key = (int(data["room"][j]), int(data["instance"][j]))
        if key not in best or data["pixels"][j] > data["pixels"][best[key]]:
            best[key] = j
    return np.array(sorted(best.values()), dtype=np.int64)


class Scorer:
    """Right share of furniture objects and wrong share of drawn labels for given thresholds."""

    def __init__(self, data: dict[str, np.ndarray]):
        from semsynth.classes import FINE_CLASSES, OUTPUT_SEMANTIC, SEMANTIC_OF, FineClass

        self.net = [str(c) for c in OUTPUT_SEMANTIC if str(c) != "other"]
        m = np.zeros((len(FINE_CLASSES), len(self.net)))
        for i, c in enumerate(FINE_CLASSES):
            m[i, self.net.index(str(SEMANTIC_OF[FineClass(c)]))] = 1
        idx = objects_of(data)
        sem = data["probs"][idx, : len(FINE_CLASSES)] @ m
        self.pred = sem.argmax(axis=1)
        self.pmax = sem.max(axis=1)
        names = [str(c) for c in OUTPUT_SEMANTIC]
        self.truth = np.array([names[t] for t in data["truth"][idx]])
        self.drawn = data["drawn"][idx]
        self.furniture = self.truth != "other"
        self.stairs = np.array([self.net[c] == "stairs" for c in self.pred])

    def __call__(self, thresholds: dict[str, float]) -> tuple[float, float, int]:
        label = np.array([self.net[c] for c in self.pred], dtype=object)
        th = np.array([thresholds[self.net[c]] for c in self.pred])
        shown = np.where(self.stairs, self.drawn == "stairs", self.pmax >= th)
        right = shown & (label == self.truth)
        n_drawn = int(shown.sum())
        return (float(right.sum() / max(1, self.furniture.sum())),
                float((n_drawn - right.sum()) / max(1, n_drawn)), n_drawn)


def per_class(score: Scorer, max_wrong: float, start: float = 0.85) -> dict[str, float]:
    th = {c: start for c in score.net}
    for _ in range(3):
        for c in score.net:
            if c == "stairs":
                continue  # decided by the treads, not by a threshold
            r0, w0, _ = score(th)
            best_r, best_t = (r0 if w0 <= max_wrong else -1.0), th[c]
            for g in GRID:
                r, w, _ = score({**th, c: g})
                if w <= max_wrong and r > best_r + 1e-12:
                    best_r, best_t = r, g
            th[c] = best_t
    return th


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    from fusion_head import collect, join

    from semsynth.learning.classify import load_default

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--val", type=int, default=800, help="val-split rooms")
    ap.add_argument("--scenes-val", type=int, default=500, help="val scenes (real_frames' generator)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-wrong", type=float, default=0.05)
    ap.add_argument("--cache", help="cache dir (default $SEMSYNTH_CACHE or ~/.cache/semsynth)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    clf = load_default()
    data = collect("rooms", "val", args.val, args.seed, clf, args.cache)
    if args.scenes_val:
        data = join(data, collect("scenes", "val", args.scenes_val, args.seed, clf, args.cache))
    score = Scorer(data)
    rows = []
    print(f"{int(score.furniture.sum())} furniture and {int((~score.furniture).sum())} other objects "
          f"(largest segments) of {len(data['truth'])} validation segments")
    print("| thresholds | right % of furniture | wrong % of drawn | drawn |\n|---|---|---|---|")
    for t in SINGLE:
        r, w, n = score({c: t for c in score.net})
        rows.append({"thresholds": t, "right": r, "wrong_of_drawn": w, "drawn": n})
        print(f"| all {t:.2f} | {100 * r:.1f} | {100 * w:.1f} | {n} |")
    th = per_class(score, args.max_wrong)
    r, w, n = score(th)
    feasible = w <= args.max_wrong
    print(f"| per class ({', '.join(f'{c} {v:.2f}' for c, v in th.items() if c != 'stairs')}) | {100 * r:.1f} | "
          f"{100 * w:.1f} | {n} |")
    if not feasible:
        print(f"no per-class setting on the grid keeps the drawn labels at most {100 * args.max_wrong:.0f} % wrong")
    out = {"single": rows, "per_class": {"thresholds": th, "right": r, "wrong_of_drawn": w, "drawn": n,
                                         "feasible": feasible}, "max_wrong": args.max_wrong}
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

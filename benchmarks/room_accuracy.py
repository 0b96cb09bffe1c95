"""Classifiers on the room-segment sets (semsynth.learning.room_segments): right, sure, rejected.

    OMP_NUM_THREADS=1 python benchmarks/room_accuracy.py WEIGHTS [WEIGHTS ...] [--rooms 450] [--threshold 0.85]

For each weights file (a shipped weights file or a training checkpoint without the `other`
output) and each of the validation and test room sets (built by benchmarks/room_dataset.py,
read from the cache), on one fixed resample per segment as training evaluates
(:func:`semsynth.learning.evaluate.predict_dataset`):

* best class right: the share of furniture segments whose best semantic class is the truth;
* labelled right: the share of furniture segments whose best class is right *and* reaches
  the threshold (what the pipeline would draw);
* `other` under the threshold: the share of structure and clutter segments (walls, doors,
  people, boxes, ...) with no class reaching it.

These are segments, not objects, and walls are counted although the pipeline finds most of
them by geometry and never labels them; benchmarks/real_frames.py scores whole frames.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def score(weights: Path, split: str, rooms: int, threshold: float) -> dict:
    import torch

    from semsynth.classes import FINE_CLASSES
    from semsynth.learning.evaluate import SEM_INDEX, predict_dataset, semantic_matrix
    from semsynth.learning.pointnet import PointNet
    from semsynth.learning.room_segments import load_or_build

    try:
        ck = torch.load(weights, map_location="cpu", weights_only=True)
        model = PointNet(**ck["meta"]["model"])
    except Exception as exc:  # missing, or not a weights file of ours
        raise ValueError(f"{weights}: not a SemSynth weights file ({type(exc).__name__})") from None
    if model.config["n_classes"] != len(FINE_CLASSES):
        raise ValueError(f"{weights}: {model.config['n_classes']} outputs; this script scores 14-output models")
    ds = load_or_build(split, rooms, 0).to_dataset()
    model.load_state_dict({k: v.float() for k, v in ck["model"].items()})
    points = int(ck["meta"].get("points") or ck["meta"]["config"]["points"])
    sem = predict_dataset(model, ds, points) @ semantic_matrix().numpy()
    furn = ds.fine < len(FINE_CLASSES)
    truth = SEM_INDEX[torch.from_numpy(np.where(furn, ds.fine, 0))].numpy()
    pred, top = sem.argmax(1), sem.max(1)
    return {"furniture": int(furn.sum()), "other": int((~furn).sum()),
            "best_right": float((pred == truth)[furn].mean()),
            "labelled_right": float(((pred == truth) & (top >= threshold))[furn].mean()),
            "other_under": float((top < threshold)[~furn].mean())}


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("weights", type=Path, nargs="+")
    ap.add_argument("--rooms", type=int, default=450, help="rooms of each set (as built by room_dataset.py)")
    ap.add_argument("--threshold", type=float, default=0.85)
    args = ap.parse_args(argv)
    print("| weights | set | furniture / other segments | best class right | labelled right | `other` under the threshold |")
    print("|---|---|---|---|---|---|")
    for split in ("val", "test"):
        for w in args.weights:
            try:
                r = score(w, split, args.rooms, args.threshold)
            except ValueError as exc:
                print(exc, file=sys.stderr)
                return 2
            print(f"| {w} | {split} | {r['furniture']} / {r['other']} | {100 * r['best_right']:.1f} % | "
                  f"{100 * r['labelled_right']:.1f} % | {100 * r['other_under']:.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

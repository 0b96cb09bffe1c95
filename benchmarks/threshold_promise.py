"""What a probability threshold promises, counted on objects as benchmarks/real_frames.py scores them.

    OMP_NUM_THREADS=1 python benchmarks/real_frames.py --real /nonexistent --rooms 120 --seed 940000 \\
        --threshold 0.5 [--weights PT] --json RUN.json
    python benchmarks/threshold_promise.py RUN.json [--part rooms] [--max-wrong 0.05] [--markdown]

benchmarks/calibrate.py measures the network's probabilities on furniture and stairs segments
only; a label drawn on a wall, a door, a person or a box is a wrong label too, and on
validation rooms those are most of what goes wrong. This script reads one real_frames.py
run made at a low threshold (every object's largest segment keeps its label, its network
class ``raw_label`` and its probability ``prob``) and replays higher thresholds on it: a
label stays when its probability reaches the threshold, and a stairs label always stays
(treads, not the threshold, decide stairs: docs/REAL_ROOMS.md "Stairs first"). It prints, per
threshold, the labels drawn on objects, how many are right, how many are furniture labels
on the wrong furniture, how many lie on ``other`` objects, and the share of the drawn
labels that are wrong; then the lowest threshold that keeps that share at most
``--max-wrong`` ("of the labels drawn on these rooms, at most 5 % are wrong").

The replay is exact for labels that came straight from the network's best class. A label
that the stairs fallback gave (a sure "stairs" without a first step takes the best other
class if that reaches the threshold given "not stairs") goes where the stairs answer was not
sure, and stays where it was: the conditional probability it also needs is not stored, so
the replay may keep a few such labels that a run at that threshold drops (on the 8 real
frames, one at 0.85-0.95). Choose a threshold on validation seeds (940000 on: neither the evaluation's
910000 / 920000 nor the untouched sets), then measure it once on the others with
``real_frames.py --threshold``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

THRESHOLDS = tuple(round(0.5 + 0.05 * i, 2) for i in range(10))  # 0.50 ... 0.95


def replay(objects: list[dict], threshold: float) -> list[str | None]:
    """Each object's label had the pipeline drawn at ``threshold`` (from a lower-threshold run)."""
    out = []
    for o in objects:
        lab = o["label"] if o["found"] else None
        # the network's own class, or the stairs fallback's (raw "stairs" without treads: only
        # where that answer was sure); a stairs label hangs on treads, not on the threshold
        if lab is not None and not str(lab).startswith("stairs") and o["prob"] is not None \
                and o["prob"] < threshold and (lab == o["raw_label"] or o["raw_label"] == "stairs"):
            lab = None
        out.append(lab)
    return out


def promise(objects: list[dict], threshold: float) -> dict:
    """Counts of drawn labels at ``threshold``: right, wrong furniture, on `other`, wrong share."""
    labs = replay(objects, threshold)
    furn = [(o, lab) for o, lab in zip(objects, labs, strict=True) if o["cls"] != "other" and o["certain"]]
    other = [(o, lab) for o, lab in zip(objects, labs, strict=True) if o["cls"] == "other"]
    right = sum(lab == o["cls"] for o, lab in furn)
    wrong = sum(lab not in (None, o["cls"]) for o, lab in furn)
    on_other = sum(lab is not None for _, lab in other)
    drawn = right + wrong + on_other
    return {"threshold": threshold, "furniture": len(furn), "other": len(other), "drawn": drawn, "right": right,
            "right_pct": 100.0 * right / len(furn) if furn else None, "wrong_furniture": wrong,
            "on_other": on_other, "wrong_of_drawn_pct": 100.0 * (wrong + on_other) / drawn if drawn else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="a benchmarks/real_frames.py --json file, run at a low --threshold")
    ap.add_argument("--part", choices=("rooms", "real"), default="rooms")
    ap.add_argument("--max-wrong", type=float, default=0.05)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    try:
        objects = json.loads(args.run.read_text())[args.part]["objects"]
    except (OSError, ValueError, KeyError) as exc:
        print(f"{args.run}: not a real_frames.py result with {args.part!r} objects ({exc})", file=sys.stderr)
        return 2
    rows = [promise(objects, t) for t in THRESHOLDS]
    chosen = next((r["threshold"] for r in rows
                   if r["wrong_of_drawn_pct"] is not None and r["wrong_of_drawn_pct"] <= 100 * args.max_wrong), None)
    f = (lambda v: "-" if v is None else f"{v:.1f}")
    if args.markdown:
        print("| threshold | labels drawn | right (of furniture) | wrong furniture | on `other` | wrong of drawn % |")
        print("|---|---|---|---|---|---|")
    for r in rows:
        cells = (f"{r['threshold']:.2f}", str(r["drawn"]), f"{r['right']} / {r['furniture']} ({f(r['right_pct'])} %)",
                 str(r["wrong_furniture"]), f"{r['on_other']} / {r['other']}", f(r["wrong_of_drawn_pct"]))
        print("| " + " | ".join(cells) + " |" if args.markdown else "  ".join(cells))
    print(f"\nlowest threshold with at most {100 * args.max_wrong:.0f} % of the drawn labels wrong: {chosen}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Do two checkouts give the same outputs? Labels (scene.json) and pins on the real frames
and on rendered frames, written by one checkout and compared by another.

A speed change must not change what the pipeline draws. Run the reference checkout's
python to write its outputs, then this checkout's to compare (exit 1 on any difference):

    OMP_NUM_THREADS=1 /path/to/main/.venv/bin/python benchmarks/same_outputs.py --write ref.npz
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/same_outputs.py --compare ref.npz

Frames: every folder of ../shared/data/real/ (depth.png with its camera.yaml), the
Kinect chair frame (kinect1) and ``--frames`` rendered frames (benchmarks/pipeline.py's).
Compared per frame: the pins, and per segment its id, label, label_reason, raw_label and
treads; probabilities are compared to 1e-6 (a batch of other size may round differently).
``--unclassified-ok``: a segment this checkout did not classify (raw_label null on a wall
or a stairwell, see Pipeline._classify) may differ from the reference in raw_label and
prob; the labels, treads and pins must still be the same.
``--unsure-ok``: a segment the reference gave a probability under the pipeline's threshold
may differ in raw_label and prob (the classifier skips the views that cannot make a label
sure: Classifier.network_outputs' ``sure_at``, so such a segment keeps its first view's
answer); its label, label_reason and treads, and the pins, must still be the same.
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

FIELDS = ("id", "label", "label_reason", "raw_label", "treads", "n_points")


def outputs(real_root: Path, n_frames: int) -> dict[str, tuple[np.ndarray, list[dict]]]:
    """Frame name -> (pins, the segments' compared fields)."""
    import torch
    from pipeline import frames

    from semsynth.perception.camera import Camera
    from semsynth.pipeline import Pipeline

    torch.set_num_threads(1)
    out: dict[str, tuple[np.ndarray, list[dict]]] = {}

    def keep(name: str, res) -> None:
        segs = [{k: s.get(k) for k in (*FIELDS, "prob")} for s in res.scene["segments"]]
        out[name] = (np.asarray(res.pins), segs)

    if real_root.exists():
        for folder in sorted(p for p in real_root.iterdir() if (p / "camera.yaml").exists()):
            keep(folder.name, Pipeline(camera=Camera.from_yaml(folder / "camera.yaml")).run(folder / "depth.png"))
    pipe = Pipeline()
    for name, depth in frames(real_root / "kinect_chair_depth.png", n_frames):
        keep(name, pipe.run(depth))
    return out


def _unclassified(seg: dict) -> bool:
    """A segment the network was not asked about: a wall or a stairwell (Pipeline._classify)."""
    return seg["raw_label"] is None and (seg["label_reason"] == "wall" or seg["label"] == "stairs_down")


def main() -> int:
    shared = os.environ.get("SEMSYNTH_SHARED") or Path(__file__).resolve().parents[2] / "shared"
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--real", type=Path, default=Path(shared) / "data" / "real")
    ap.add_argument("--frames", type=int, default=20)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path)
    g.add_argument("--compare", type=Path)
    ap.add_argument("--unclassified-ok", action="store_true",
                    help="ignore raw_label and prob where this checkout did not classify (walls, stairwells)")
    ap.add_argument("--unsure-ok", action="store_true",
                    help="ignore raw_label and prob where the reference's prob is under the threshold")
    args = ap.parse_args()
    got = outputs(args.real, args.frames)
    if args.write:
        np.savez_compressed(args.write, **{f"pins/{k}": v[0] for k, v in got.items()},
                            segments=json.dumps({k: v[1] for k, v in got.items()}))
        print(f"{len(got)} frames written to {args.write}")
        return 0
    threshold = None
    if args.unsure_ok:
        from semsynth.pipeline import Pipeline

        threshold = Pipeline().prob_threshold
    ref = np.load(args.compare)
    ref_segs = json.loads(str(ref["segments"]))
    bad = []
    for name, (pins, segs) in got.items():
        if name not in ref_segs:
            bad.append(f"{name}: not in the reference")
            continue
        if not np.array_equal(pins, ref[f"pins/{name}"]):
            bad.append(f"{name}: pins differ in {int((pins != ref[f'pins/{name}']).sum())} pins")
        want = ref_segs[name]
        if args.unclassified_ok and len(segs) == len(want):
            segs = [dict(s, raw_label=w["raw_label"], prob=w["prob"]) if _unclassified(s) else s
                    for s, w in zip(segs, want, strict=True)]
        if threshold is not None and len(segs) == len(want):
            segs = [dict(s, raw_label=w["raw_label"], prob=w["prob"])
                    if w["prob"] is not None and s["prob"] is not None and w["prob"] < threshold else s
                    for s, w in zip(segs, want, strict=True)]
        if [{k: s[k] for k in FIELDS} for s in segs] != [{k: s[k] for k in FIELDS} for s in want]:
            bad.append(f"{name}: segments differ ({len(segs)} against {len(want)})")
        elif any((a["prob"] is None) != (b["prob"] is None) or
                 (a["prob"] is not None and abs(a["prob"] - b["prob"]) > 1e-6) for a, b in zip(segs, want, strict=True)):
            bad.append(f"{name}: probabilities differ")
    missing = set(ref_segs) - set(got)
    bad += [f"{m}: only in the reference" for m in sorted(missing)]
    n_seg = sum(len(v[1]) for v in got.values())
    print(f"{len(got)} frames, {n_seg} segments: " + ("identical" if not bad else f"{len(bad)} differ"))
    for b in bad:
        print("  " + b)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

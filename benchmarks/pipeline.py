"""Pipeline speed: median milliseconds per stage over the real frame and 20 synthetic frames.

Run with one thread (the Makefile's ``make bench`` sets OMP_NUM_THREADS=1):

    OMP_NUM_THREADS=1 python benchmarks/pipeline.py [--real PATH] [--frames 20] [--json out.json] [--cpu-time]

Target (issue #2): the pipeline without classification <= 25 ms median per 640 x 480
frame on one core. The DBSCAN segmentation (the paper's) is reported beside the fast one,
with the adjusted Rand index between their segmentations.

Issue #11 adds three measurements (``--only-issue11`` runs just these):

* the whole default pipeline (PointNet included) on the real Kinect chair frame, median of
  ``--repeats`` x 10 runs with the worst beside it (target <= 25 ms), and the one-shot
  ``synthesize()`` against ``Pipeline.run`` (the classifier must load once per process);
* larger frames (1280 x 720 RealSense-like, 1024 x 1024 Azure-like, 1440 x 1080) of one
  rendered room against the same room at 640 x 480, in the same process (target: within
  2 x the VGA time).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

STAGES = ("load", "ground", "transform", "segment", "features", "classify", "synthesis", "total")


def frames(real: Path | None, n: int) -> list[tuple[str, np.ndarray]]:
    from semsynth.io.depthio import load_depth
    from semsynth.perception.camera import Camera, Pose
    from semsynth.sim import make_scene, render

    cam = Camera.preset("kinect1")
    out = []
    if real is not None and real.exists():
        out.append(("real", load_depth(real, cam)))
    kinds = ("room", "stairs_up", "stairs_down", "room")
    for i in range(n):
        scene = make_scene(seed=i, kind=kinds[i % len(kinds)])
        pose = Pose(1.0 + 0.05 * (i % 8), pitch_deg=float(5 * (i % 7)), roll_deg=float((i % 5) - 2))
        out.append((f"sim{i:02d}", render(scene, cam, pose, noise=True, seed=i).depth))
    return out


def bench(pipe, data, repeats: int) -> tuple[dict[str, float], float]:
    """Median ms per stage over every frame and repeat, and the worst frame's total
    (each frame's median total over the repeats, then the largest)."""
    per_stage: dict[str, list[float]] = {s: [] for s in STAGES}
    per_frame: list[list[float]] = [[] for _ in data]
    for _ in range(repeats):
        for i, (_, depth) in enumerate(data):
            t = pipe.run(depth).scene["timing_ms"]
            for s in STAGES:
                per_stage[s].append(t.get(s, 0.0))
            per_frame[i].append(t["total"])
    return {s: statistics.median(v) for s, v in per_stage.items()}, max(statistics.median(v) for v in per_frame)


def issue11(real: Path | None, repeats: int, large: bool = True) -> dict:
    """The issue #11 measurements (see the module docstring)."""
    from semsynth.io.depthio import load_depth
    from semsynth.perception.camera import Camera
    from semsynth.pipeline import Pipeline, synthesize
    from semsynth.sim import make_scene, render

    out: dict = {}
    if real is not None and real.exists():
        depth = load_depth(real, Camera.preset("kinect1"))
        pipe = Pipeline()
        pipe.run(depth)
        runs = [pipe.run(depth).scene["timing_ms"] for _ in range(10 * repeats)]
        out["real_with_classifier_ms"] = {s: statistics.median(t.get(s, 0.0) for t in runs) for s in STAGES}
        out["real_with_classifier_worst_ms"] = max(t["total"] for t in runs)
        out["real_segments"] = len(pipe.run(depth).scene["segments"])
        one_shot = []
        for _ in range(5):
            t0 = time.perf_counter()
            synthesize(depth)
            one_shot.append((time.perf_counter() - t0) * 1000.0)
        out["synthesize_ms"] = statistics.median(one_shot)
    if not large:
        return out
    scene = make_scene(seed=3, kind="furniture")
    sizes = {"640x480": (640, 480), "1280x720": (1280, 720), "1024x1024": (1024, 1024), "1440x1080": (1440, 1080)}
    frames = {}
    for name, (w, h) in sizes.items():
        # one horizontal field of view (Kinect v1's 57.6 degrees) at every size
        f = w / (2 * 0.549)
        cam = Camera(fx=f, fy=f, cx=w / 2 - 0.5, cy=h / 2 - 0.5, width=w, height=h, name=name)
        frames[name] = (cam, render(scene, cam, scene.pose, noise=True, seed=3).depth)
    large = {}
    for name, (cam, depth) in frames.items():
        pipe = Pipeline(camera=cam)
        pipe.run(depth)
        large[name] = statistics.median(pipe.run(depth).scene["timing_ms"]["total"] for _ in range(3 * repeats))
    out["large_frames_ms"] = large
    out["large_over_vga"] = {k: v / large["640x480"] for k, v in large.items()}
    return out


def main() -> int:
    import torch

    from semsynth.pipeline import keep_freed_memory

    torch.set_num_threads(1)
    keep_freed_memory()  # as the semsynth command runs (semsynth.cli.main)
    ap = argparse.ArgumentParser(description=__doc__)
    shared = os.environ.get("SEMSYNTH_SHARED") or Path(__file__).resolve().parents[2] / "shared"
    default_real = Path(shared) / "data" / "real" / "kinect_chair_depth.png"
    ap.add_argument("--real", type=Path, default=default_real)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path, default=Path("benchmarks/results/pipeline.json"))
    ap.add_argument("--only-issue11", action="store_true", help="only the issue #11 measurements")
    ap.add_argument("--only-real", action="store_true",
                    help="only the real-frame measurement with the classifier (for A/B runs against another checkout)")
    ap.add_argument("--cpu-time", action="store_true",
                    help="stage times in this thread's CPU time, not the wall clock (a machine shared with other work)")
    args = ap.parse_args()
    if args.cpu_time:
        # every stage clock of this process reads time.perf_counter (pipeline.StageClock):
        # the thread's CPU time leaves out the time other processes hold the core. On this
        # project's shared 2-core machine (load 3.3-5.5), alternating main / branch runs of
        # the same two checkouts: the total's pair ratios median x1.15, lowest x1.09 in CPU
        # time (8 pairs) against median x1.05, x0.77-1.53 on the wall clock (10 pairs)
        # (issue #11 item 8's third pass, README "Speed")
        time.perf_counter = time.thread_time
    # the scene warnings (no objects, a segment outside the pin area) are the frames' own, not
    # the benchmark's: each of the hundreds of runs would log them again
    logging.getLogger("semsynth").setLevel(logging.ERROR)
    extra = issue11(args.real, args.repeats, large=not args.only_real)
    if "real_with_classifier_ms" in extra:
        med = extra["real_with_classifier_ms"]
        print(f"real Kinect chair frame, default pipeline with PointNet ({extra['real_segments']} segments), "
              f"median ms per stage over {10 * args.repeats} runs, one thread:")
        print("  " + "  ".join(f"{s} {med[s]:.2f}" for s in STAGES) +
              f"  (worst total {extra['real_with_classifier_worst_ms']:.1f})")
        print(f"  synthesize() one-shot: {extra['synthesize_ms']:.1f} ms median against Pipeline.run {med['total']:.1f} ms")
    if args.only_real:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"issue11": extra, "time": time.time()}, indent=2))
        return 0
    print("larger frames (one rendered room, default pipeline), median total ms and ratio to 640 x 480:")
    for k, v in extra["large_frames_ms"].items():
        print(f"  {k:>10}: {v:7.1f} ms  x{extra['large_over_vga'][k]:.2f}")
    if args.only_issue11:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"issue11": extra, "time": time.time()}, indent=2))
        return 0

    from semsynth.perception.segment import agreement
    from semsynth.pipeline import Pipeline

    data = frames(args.real, args.frames)
    configs = {
        "fast, no classifier": dict(segmentation="fast", classifier=None),
        "fast + PointNet": dict(segmentation="fast", classifier="default"),
        "dbscan, no classifier": dict(segmentation="dbscan", classifier=None),
        "ransac ground, fast": dict(segmentation="fast", classifier=None, ground="ransac"),
    }
    results, worst = {}, {}
    for name, kw in configs.items():
        pipe = Pipeline(**kw)
        pipe.run(data[0][1])  # warm-up: first-call allocations, torch lazy init
        results[name], worst[name] = bench(pipe, data, 1 if "dbscan" in name else args.repeats)

    fast, slow = (
        Pipeline(segmentation="fast", classifier=None),
        Pipeline(segmentation="dbscan", classifier=None),
    )
    ari, ari_both, miou, names = [], [], [], []
    for name, depth in data:
        a, b = fast.run(depth).segmentation, slow.run(depth).segmentation
        if a is not None and b is not None:
            agree = agreement(b.labels, a.labels)
            ari.append(agree.ari)
            ari_both.append(agree.ari_both)
            miou.append(agree.matched_iou)
            names.append(f"{name} ({agree.n_a} DBSCAN / {agree.n_b} fast segments)")

    header = f"{'configuration':<24}" + "".join(f"{s:>10}" for s in STAGES) + f"{'worst':>10}"
    print(f"{len(data)} frames (640 x 480), median ms per stage, one thread; worst = the slowest frame's total")
    print(header)
    print("-" * len(header))
    for name, med in results.items():
        print(f"{name:<24}" + "".join(f"{med[s]:>10.2f}" for s in STAGES) + f"{worst[name]:>10.2f}")
    print(
        f"DBSCAN vs fast segmentation over {len(ari)} frames (median / min): adjusted Rand index "
        f"{statistics.median(ari):.3f} / {min(ari):.3f}, ARI where both label "
        f"{statistics.median(ari_both):.3f} / {min(ari_both):.3f}, matched IoU "
        f"{statistics.median(miou):.3f} / {min(miou):.3f}"
    )
    print("lowest adjusted Rand index: " + ", ".join(
        f"{names[i]} {ari[i]:.3f} (matched IoU {miou[i]:.3f})" for i in np.argsort(ari)[:3]))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "frames": len(data),
                "median_ms": results,
                "worst_total_ms": worst,
                "agreement_frames": names,
                "ari_fast_vs_dbscan": ari,
                "ari_both": ari_both,
                "matched_iou": miou,
                "issue11": extra,
                "time": time.time(),
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ground stage alone on rendered rooms with known truth: camera height and floor angle.

    OMP_NUM_THREADS=1 python benchmarks/ground_rooms.py [--rooms 120] [--seed 950000] [--pits 0]
        [--method dcgd|ransac] [--json OUT] [--markdown]

Rooms are benchmarks/real_frames.py's (:func:`rendered_room`: furniture, stairs up and down,
Kinect v1, Kinect v2 and RealSense sensor models, held-out furniture styles); ``--pits N`` adds N
rooms of semsynth.sim's "hole" kind (a drop 0.3-1.2 m deep ahead, seeds from the same seed0 +
500) with the same pose jitter, the case ``below_weight`` protects: a pit's bottom must not be
taken for the floor. For every frame :func:`semsynth.perception.ground.detect_ground` is run on
the back-projected depth as Pipeline.run does; the estimate is compared with the rendered pose:
camera height error (m) and the angle between the estimated and the true floor normal (deg).
A frame with no floor found counts as off (its errors as infinite).

Seeds: 910000 and 920000 are the held-out rooms of benchmarks/real_frames.py (keep them for a
final check), 930000 was used for a decision, 940000... are benchmarks/calibrate.py's, 100000...
and 200000... benchmarks/fusion_head.py's scenes; 950000... are free for design.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
from collections import defaultdict
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

OFF_M = 0.10  # the brief's "off": more than 10 cm of camera-height error
PIT_SEED_OFFSET = 500  # pit rooms' seeds: seed0 + 500 + i (clear of the rooms' seed0 + i)


def pit_room(i: int, seed0: int):
    """A "hole" room (drop ahead) posed as :func:`real_frames.rendered_room` poses its rooms."""
    from real_frames import ROOM_SENSORS

    from semsynth.sim import make_scene, render_worn

    seed = seed0 + PIT_SEED_OFFSET + i
    sensor = ROOM_SENSORS[i % len(ROOM_SENSORS)]
    spec = make_scene(seed, kind="hole")
    cam, frame = render_worn(spec, sensor, seed)
    return f"hole_{seed}_{sensor}", sensor, cam, frame, spec


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a[:3], float), np.asarray(b[:3], float)
    c = abs(float(a @ b)) / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(1.0, c)))


def measure(name: str, sensor: str, cam, frame, method: str) -> dict:
    from semsynth.perception.ground import detect_ground

    res = detect_ground(cam.backproject(frame.depth), cam, method=method)
    true = frame.pose
    parts = name.split("_")  # kind_seed_sensor
    kind = "_".join(parts[: next(k for k, s in enumerate(parts) if s.isdigit())])
    row = {"frame": name, "sensor": sensor, "kind": kind, "true_height_m": round(true.height_m, 3),
           "found": res.found}
    if res.found:
        row["height_m"] = round(res.pose.height_m, 3)
        row["height_err_m"] = round(abs(res.pose.height_m - true.height_m), 4)
        row["angle_err_deg"] = round(angle_deg(res.plane, true.floor_plane_cam()), 3)
    else:
        row["height_m"] = None
        row["height_err_m"] = math.inf
        row["angle_err_deg"] = math.inf
    return row


def block(rows: list[dict]) -> dict:
    h = [r["height_err_m"] for r in rows]
    a = [r["angle_err_deg"] for r in rows]
    return {"frames": len(rows), "median_height_err_m": statistics.median(h), "worst_height_err_m": max(h),
            "off_pct": 100.0 * sum(x > OFF_M for x in h) / len(rows),
            "median_angle_err_deg": statistics.median(a), "worst_angle_err_deg": max(a),
            "not_found": sum(not r["found"] for r in rows)}


def table(rows: list[dict], markdown: bool) -> str:
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        groups[f"sensor {r['sensor']}"].append(r)
        groups[f"kind {r['kind']}"].append(r)
    head = ["", "frames", "height err median (cm)", "worst (cm)", f"> {OFF_M * 100:.0f} cm %",
            "angle median (deg)", "worst (deg)", "not found"]
    body = []
    for name, rs in [*sorted(groups.items()), ("all", rows)]:
        b = block(rs)
        body.append([name, str(b["frames"]), f"{100 * b['median_height_err_m']:.1f}",
                     f"{100 * b['worst_height_err_m']:.1f}", f"{b['off_pct']:.1f}",
                     f"{b['median_angle_err_deg']:.2f}", f"{b['worst_angle_err_deg']:.2f}", str(b["not_found"])])
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in body]
    else:
        w = [max(len(x) for x in col) for col in zip(head, *body, strict=True)]
        lines = ["  ".join(x.ljust(n) for x, n in zip(r, w, strict=True)) for r in [head, *body]]
    off = sorted((r for r in rows if r["height_err_m"] > OFF_M), key=lambda r: -r["height_err_m"])
    lines.append("")
    lines.append(f"frames > {OFF_M * 100:.0f} cm off: " + (", ".join(
        f"{r['frame']} (true {r['true_height_m']:.2f}, est {r['height_m'] if r['height_m'] is not None else '-'})"
        for r in off) or "none"))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from real_frames import rendered_room

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rooms", type=int, default=120)
    ap.add_argument("--seed", type=int, default=950_000, help="first room's seed (950000: free for design)")
    ap.add_argument("--pits", type=int, default=0, help="add this many 'hole' rooms (drop ahead)")
    ap.add_argument("--method", default="dcgd", choices=("dcgd", "ransac"))
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    rows = []
    for i in range(args.rooms):
        name, sensor, cam, frame, _ = rendered_room(i, args.seed)
        rows.append(measure(name, sensor, cam, frame, args.method))
    for i in range(args.pits):
        name, sensor, cam, frame, _ = pit_room(i, args.seed)
        rows.append(measure(name, sensor, cam, frame, args.method))
    print(f"ground stage ({args.method}) on {args.rooms} rendered rooms from seed {args.seed}"
          + (f" and {args.pits} pit rooms" if args.pits else ""))
    print(table(rows, args.markdown))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

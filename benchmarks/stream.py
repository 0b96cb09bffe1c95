"""Streams on rendered walks: throughput, label flips, footprint jitter, redraws and latency.

    OMP_NUM_THREADS=1 python benchmarks/stream.py [--seeds 0 1 2] [--speeds 0.6 1.0 1.4]
        [--duration 10] [--json out.json] [--markdown]

Each walk (semsynth.sim.walk, 15 frames/s, Kinect v1 noise) goes through, frame by frame and
in one process on one thread:

* per-frame mode: :class:`semsynth.pipeline.Pipeline` on every frame (the baseline);
* stream mode: :class:`semsynth.stream.StreamProcessor` for each device (basisr, graphiti,
  dotpad), with the refresh-aware scheduler (no display waits: the device model runs in
  simulated time).

Walks: "furniture" rooms where a person steps into the corridor 3 s in (the new obstacle),
and "hole" rooms with a drop-off in the floor. Measured, per walk, then median and worst:

* throughput: stream frames per second (processing only, in the process's CPU time so that
  the other jobs on a shared machine do not count; basisr, classifier on);
* label flips per object-minute: for each furniture object while it is visible (>= 300
  valid pixels), the label the display shows for it (per-frame: its largest segment's
  label; stream: its track's) changes between consecutive frames where it is shown;
  object-minutes = its visible frames / 15 / 60. Also the share of those object-frames
  showing the right label;
* footprint jitter: the frame-to-frame change of (shown centroid pin - true centroid pin),
  in pins on basisr, where the true centroid is the object's bounding-box centre seen from
  the true camera pose: what the footprint moves beyond what the walk explains (median, and
  the share of frames where it jumps by a pin or more, which a finger notices);
* pins changed per redraw and redraws per minute, per device;
* latency from the obstacle's (or the drop-off's) first visible frame to its pins being
  drawn, per device, and the metres walked meanwhile (latency x walking speed). "Drawn":
  the first redraw after that frame that leaves 3 or more pins under the obstacle's true
  footprint raised, at the end of the units holding them; for the drop-off,
  the first redraw with hole pins in the corridor (on a binary device: with the hole's
  texture dots raised there, semsynth.tactile.device.fit.hole_dots).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

DEVICES = ("basisr", "graphiti", "dotpad")
MIN_VISIBLE_PX = 300  # an object "is visible" from this many valid pixels (a 15 x 20 px patch)
FPS = 15.0
# pins up under an obstacle's true footprint for it to count as shown: a camera sees its front
# only, which on a 40-row display is one row deep; 3 pins in a row span 7-9 mm, a finger pad
MIN_FELT_PINS = 3
DEBUG = bool(os.environ.get("SEMSYNTH_BENCH_DEBUG"))


def instance_of_segments(seg_labels: np.ndarray, instance: np.ndarray, n_seg: int) -> dict[int, int]:
    """segment id -> truth object index (the majority of its pixels; -1 for floor structure/walls' none)."""
    sel = seg_labels >= 0
    s = seg_labels[sel].astype(np.int64)
    o = instance[sel].astype(np.int64) + 1
    n_obj = int(o.max(initial=0)) + 1
    counts = np.bincount(s * n_obj + o, minlength=n_seg * n_obj).reshape(n_seg, n_obj)
    best = counts.argmax(axis=1)
    return {i: int(best[i]) - 1 for i in range(n_seg) if counts[i].sum() and best[i] > 0
            and counts[i, best[i]] >= 0.5 * counts[i].sum()}


def truth_label(obj) -> str | None:
    if obj.semantic == "stairs":
        return "stairs_down" if obj.kind == "stairs_down" else "stairs_up"
    return obj.semantic


def count_flips(seq: list) -> int:
    shown = [s for s in seq if s is not _MISSING]
    return sum(1 for a, b in zip(shown, shown[1:], strict=False) if a != b)


_MISSING = object()


def run_walk(seed: int, speed: float, kind: str, duration: float, classifier, evidence=None) -> dict:
    from semsynth.perception.camera import Camera
    from semsynth.pipeline import Pipeline
    from semsynth.sim.walk import WalkParams, make_walk, render_walk
    from semsynth.stream.run import StreamProcessor
    from semsynth.tactile.synthesis import PinMapper

    cam = Camera.preset("kinect1")
    params = WalkParams(speed_m_s=speed, fps=FPS, duration_s=duration,
                        appear_at_s=3.0 if kind == "furniture" else None)
    walk = make_walk(seed, params, kind=kind)
    per_frame = Pipeline(camera=cam, device="basisr", classifier=classifier)
    procs = {d: StreamProcessor(camera=cam, device=d, classifier=classifier, evidence=evidence) for d in DEVICES}
    mapper = PinMapper(per_frame.device, per_frame.view)
    n_obj = len(walk.scene.objects)
    geo = walk.scene.object_geometry()
    labels = {"frame": [[] for _ in range(n_obj)], "stream": [[] for _ in range(n_obj)]}
    resid = {"frame": [[] for _ in range(n_obj)], "stream": [[] for _ in range(n_obj)]}
    correct = {"frame": [0, 0], "stream": [0, 0]}
    track_obj: dict[str, dict[int, int]] = {d: {} for d in DEVICES}
    t_proc = {"frame": [], **{d: [] for d in DEVICES}}
    first_visible = {"obstacle": None, "drop": None}
    frame_pins_changed = []
    prev_frame_pins = None
    for wf in render_walk(walk, cam):
        fr = wf.frame
        depth = fr.depth
        if not np.isfinite(depth).any():  # nothing in range (never in these walks; per-frame mode refuses it)
            continue
        tic = time.process_time()
        res = per_frame.run(depth)
        t_proc["frame"].append(time.process_time() - tic)
        if prev_frame_pins is not None:
            frame_pins_changed.append(int((res.pins != prev_frame_pins).sum()))
        prev_frame_pins = res.pins
        stream_res = {}
        for d, proc in procs.items():
            tic = time.process_time()
            stream_res[d] = proc.process(depth, wf.t, wf.index, trusted=True)
            t_proc[d].append(time.process_time() - tic)
        # truth: events
        wp = wf.walk_pose
        if walk.appear_index is not None and first_visible["obstacle"] is None:
            o = fr.objects[walk.appear_index]
            z = o.visible_centroid_m[2]
            if o.n_valid >= MIN_VISIBLE_PX and 0.8 <= z <= 4.0:
                first_visible["obstacle"] = wf.t
        if walk.hole_rect is not None and first_visible["drop"] is None:
            pg = fr.points_ground
            with np.errstate(invalid="ignore"):
                corridor = fr.hole_mask & fr.valid & (np.abs(pg[..., 0]) <= 0.4) & (pg[..., 2] >= 0.8) \
                    & (pg[..., 2] <= 4.0)
            if int(corridor.sum()) >= MIN_VISIBLE_PX:
                first_visible["drop"] = wf.t
        # per-object labels and centroids
        inv = np.linalg.inv(wp.world_from_ground())
        seg_f = instance_of_segments(res.segmentation.labels, fr.instance, len(res.segments)) \
            if res.segmentation is not None else {}
        best_seg: dict[int, int] = {}
        for sidx, oi in seg_f.items():
            if oi not in best_seg or res.segments[sidx].n_points > res.segments[best_seg[oi]].n_points:
                best_seg[oi] = sidx
        sb = stream_res["basisr"]
        seg_s = instance_of_segments(sb.segmentation.labels, fr.instance, len(sb.segments)) \
            if sb.segmentation is not None else {}
        for d in DEVICES:
            r = stream_res[d]
            if r.segmentation is None:
                continue
            m = seg_s if d == "basisr" else instance_of_segments(r.segmentation.labels, fr.instance,
                                                                  len(r.segments))
            for tr in r.tracks:
                if tr.seen_now and tr.segment_index in m:
                    track_obj[d][tr.id] = m[tr.segment_index]
        tracks_by_obj: dict[int, object] = {}
        for tr in sb.tracks:
            oi = track_obj["basisr"].get(tr.id)
            if oi is not None and tr.confirmed and (oi not in tracks_by_obj or tr.hits > tracks_by_obj[oi].hits):
                tracks_by_obj[oi] = tr
        for k, o in enumerate(fr.objects):
            if o.semantic is None or o.n_valid < MIN_VISIBLE_PX:
                continue
            lo, hi, _ = geo[k]
            cw = np.append((lo + hi) / 2.0, 1.0)
            cg = (inv @ cw)[[0, 2]]
            true_pin = mapper.to_pin(cg[None])[0]
            want = truth_label(o)
            if k in best_seg:
                lab = res.scene["segments"][best_seg[k]]["label"]
                labels["frame"][k].append(lab)
                correct["frame"][0] += lab == want
                correct["frame"][1] += 1
                c = res.segments[best_seg[k]].centroid_m[[0, 2]]
                resid["frame"][k].append((wf.index, mapper.to_pin(c[None])[0] - true_pin))
            else:
                labels["frame"][k].append(_MISSING)
            tr = tracks_by_obj.get(k)
            if tr is not None and sb.world is not None:
                lab = tr.evidence.label
                labels["stream"][k].append(lab)
                if DEBUG:
                    print(wf.index, k, o.kind, want, "stream", tr.id, lab, dict(tr.evidence.scores), file=sys.stderr)
                correct["stream"][0] += lab == want
                correct["stream"][1] += 1
                c = sb.world.to_ground_xz(tr.shown_centroid_w[[0, 2]][None])[0]
                resid["stream"][k].append((wf.index, mapper.to_pin(c[None])[0] - true_pin))
            else:
                labels["stream"][k].append(_MISSING)
    duration_s = walk.poses[-1].t + 1.0 / FPS
    out = {"seed": seed, "speed_m_s": speed, "kind": kind, "frames": len(t_proc["frame"])}
    out["fps"] = {m: round(len(v) / sum(v), 1) for m, v in t_proc.items()}
    for mode in ("frame", "stream"):
        flips = sum(count_flips(seq) for seq in labels[mode])
        minutes = sum(len(seq) for seq in labels[mode]) / FPS / 60.0
        out[f"flips_per_obj_min_{mode}"] = round(flips / minutes, 2) if minutes else None
        out[f"flips_{mode}"] = flips
        out[f"label_right_{mode}"] = round(correct[mode][0] / correct[mode][1], 3) if correct[mode][1] else None
        jumps = []
        for seq in resid[mode]:
            for (i0, r0), (i1, r1) in zip(seq, seq[1:], strict=False):
                if i1 == i0 + 1:
                    jumps.append(float(np.hypot(*(r1 - r0))))
        out[f"jitter_pins_{mode}"] = round(float(np.median(jumps)), 3) if jumps else None
        out[f"jumps_1pin_{mode}"] = round(float(np.mean(np.array(jumps) >= 1.0)), 3) if jumps else None
    out["object_minutes"] = round(sum(len(s) for s in labels["frame"]) / FPS / 60.0, 3)
    out["per_frame_pins_changed_median"] = float(np.median(frame_pins_changed)) if frame_pins_changed else 0.0
    out["devices"] = {}
    for d, proc in procs.items():
        st = proc.scheduler.stats(duration_s)
        lat = {}
        for ev, t0 in first_visible.items():
            if t0 is None:
                continue
            felt = None
            for u in proc.scheduler.updates:
                if u.t < t0:
                    continue
                if ev == "obstacle":
                    rows = _raised_at_obstacle(walk, u, proc)
                    if rows is not None:
                        felt = u.felt_at(rows)
                elif u.hole_rows is not None:
                    felt = u.felt_at(u.hole_rows)
                if felt is not None:
                    break
            lat[ev] = None if felt is None else round(felt - t0, 3)
        out["devices"][d] = {**st, "latency_s": lat}
    return out


def _raised_at_obstacle(walk, u, proc) -> tuple[int, int] | None:
    """Rows of the raised pins under the obstacle's true footprint, when update ``u`` raised at
    least MIN_FELT_PINS there."""
    import cv2

    k = min(int(round(u.t * FPS)), len(walk.poses) - 1)
    inv = np.linalg.inv(walk.poses[k].world_from_ground())
    foot = walk.scene.object_geometry()[walk.appear_index][2]
    g = (inv @ np.column_stack([foot[:, 0], np.zeros(len(foot)), foot[:, 1], np.ones(len(foot))]).T).T
    rc = proc.mapper.to_pin(g[:, [0, 2]])
    mask = np.zeros((proc.device.rows, proc.device.cols), np.uint8)
    cv2.fillPoly(mask, [np.rint(rc[:, ::-1]).astype(np.int32).reshape(-1, 1, 2)], 1)
    mask = mask.astype(bool) & proc.device.active_mask()
    if not mask.any():
        return None
    raised = (u.frame >= (2 if proc.device.n_levels >= 3 else 1)) & mask
    if raised.sum() < MIN_FELT_PINS:
        return None
    rr = np.flatnonzero(raised.any(axis=1))
    return int(rr.min()), int(rr.max())


def summarise(rows: list[dict]) -> dict:
    def med_worst(values, worst=max):
        v = [x for x in values if x is not None]
        return (round(statistics.median(v), 3), round(worst(v), 3)) if v else (None, None)

    s = {"walks": len(rows)}
    s["fps_stream_basisr"] = med_worst([r["fps"]["basisr"] for r in rows], min)
    s["fps_frame"] = med_worst([r["fps"]["frame"] for r in rows], min)
    for mode in ("frame", "stream"):
        s[f"flips_per_obj_min_{mode}"] = med_worst([r[f"flips_per_obj_min_{mode}"] for r in rows])
        s[f"label_right_{mode}"] = med_worst([r[f"label_right_{mode}"] for r in rows], min)
        s[f"jitter_pins_{mode}"] = med_worst([r[f"jitter_pins_{mode}"] for r in rows])
        s[f"jumps_1pin_{mode}"] = med_worst([r[f"jumps_1pin_{mode}"] for r in rows])
    tot = {m: sum(r[f"flips_{m}"] for r in rows) for m in ("frame", "stream")}
    s["flips_total"] = tot
    s["flip_ratio_pooled"] = round(tot["frame"] / tot["stream"], 2) if tot["stream"] else math.inf
    s["devices"] = {}
    for d in DEVICES:
        dv = [r["devices"][d] for r in rows]
        entry = {"redraws_per_min": med_worst([x["redraws_per_min"] for x in dv]),
                 "pins_per_redraw": med_worst([x["pins_per_redraw_median"] for x in dv]),
                 "busy_fraction": med_worst([x["busy_fraction"] for x in dv])}
        for ev in ("obstacle", "drop"):
            for speed in sorted({r["speed_m_s"] for r in rows}):
                lats = [r["devices"][d]["latency_s"].get(ev) for r in rows
                        if r["speed_m_s"] == speed and ev in r["devices"][d]["latency_s"]]
                if not lats:
                    continue
                never = sum(x is None for x in lats)
                m, w = med_worst(lats)
                entry[f"{ev}@{speed}"] = {"latency_s": (m, w), "metres": (None if m is None else round(m * speed, 2),
                                                                            None if w is None else round(w * speed, 2)),
                                          "n": len(lats), "never": never}
        s["devices"][d] = entry
    return s


def markdown(s: dict, rows: list[dict]) -> str:
    f = lambda mw: "n/a" if mw[0] is None else f"{mw[0]} / {mw[1]}"  # noqa: E731
    lines = [f"{s['walks']} walks (median / worst).", "",
             "| | per-frame mode | stream mode |", "|---|---|---|",
             f"| frames/s, one thread (worst = slowest walk) | {f(s['fps_frame'])} | {f(s['fps_stream_basisr'])} |",
             f"| label flips per object-minute | {f(s['flips_per_obj_min_frame'])} | {f(s['flips_per_obj_min_stream'])} |",
             f"| label flips, all walks | {s['flips_total']['frame']} | {s['flips_total']['stream']} "
             f"(ratio {s['flip_ratio_pooled']}) |",
             f"| object-frames with the right label (worst = lowest) | {f(s['label_right_frame'])} | "
             f"{f(s['label_right_stream'])} |",
             f"| footprint jitter: median move per frame beyond the walk's, pins (basisr) | "
             f"{f(s['jitter_pins_frame'])} | {f(s['jitter_pins_stream'])} |",
             f"| share of frames where a footprint jumps >= 1 pin | {f(s['jumps_1pin_frame'])} | "
             f"{f(s['jumps_1pin_stream'])} |",
             "", "| device | redraws/min | pins changed per redraw | share of time drawing |", "|---|---|---|---|"]
    med_frame = statistics.median(r["per_frame_pins_changed_median"] for r in rows)
    for d in DEVICES:
        e = s["devices"][d]
        lines.append(f"| {d} | {f(e['redraws_per_min'])} | {f(e['pins_per_redraw'])} | {f(e['busy_fraction'])} |")
    lines.append(f"| (per-frame mode, basisr: a redraw every frame) | {60 * FPS:.0f} | {med_frame} | |")
    lines += ["", "| device | event | walking speed m/s | latency s | metres walked before felt | felt in |",
              "|---|---|---|---|---|---|"]
    for d in DEVICES:
        for key, e in s["devices"][d].items():
            if "@" not in key:
                continue
            ev, speed = key.split("@")
            lines.append(f"| {d} | {'new obstacle' if ev == 'obstacle' else 'drop-off'} | {speed} | "
                         f"{f(e['latency_s'])} | {f(e['metres'])} | {e['n'] - e['never']} of {e['n']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from semsynth.pipeline import keep_freed_memory

    keep_freed_memory()  # as the semsynth command runs (semsynth.cli.main)
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--speeds", type=float, nargs="+", default=[0.6, 1.0, 1.4])
    ap.add_argument("--kinds", nargs="+", default=["furniture", "hole"])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--json", help="write all results here")
    ap.add_argument("--markdown", action="store_true", help="print the README tables")
    ap.add_argument("--none-switch-ratio", type=float, default=None,
                    help="stream label fusion: the lead a label needs over 'none' (default: as any switch, 2)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    import logging

    logging.getLogger("semsynth").setLevel(logging.ERROR)  # per-frame mode logs each frame's warnings
    from semsynth.learning.classify import load_default
    from semsynth.stream.tracking import EvidenceParams

    clf = load_default()
    evidence = EvidenceParams(none_switch_ratio=args.none_switch_ratio)
    rows = []
    for kind in args.kinds:
        for speed in args.speeds:
            for seed in args.seeds:
                t = time.perf_counter()
                r = run_walk(seed, speed, kind, args.duration, clf, evidence)
                rows.append(r)
                print(f"{kind} seed {seed} speed {speed}: {json.dumps({k: v for k, v in r.items() if k != 'devices'})}"
                      f" latency {({d: r['devices'][d]['latency_s'] for d in DEVICES})} "
                      f"({time.perf_counter() - t:.0f} s)", file=sys.stderr)
    s = summarise(rows)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"summary": s, "walks": rows}, fh, indent=2)
    print(markdown(s, rows) if args.markdown else json.dumps(s, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Labels a blind user can trust: the pipeline scored on real frames and held-out rendered rooms.

    OMP_NUM_THREADS=1 python benchmarks/real_frames.py [--real DIR] [--rooms 30] [--fusion on|off|FILE] [--weights PT]
        [--threshold P] [--pits 0] [--markdown] [--json OUT]

Real frames: every folder of ``DIR`` (default ../shared/data/real) with depth.png,
camera.yaml and frame.json; skipped with a message when the folder is absent. Scoring
follows issue #11 item 7, on segments.png (the pipeline's own segment image):

* a segment is *on* an object when at least half of its pixels lie inside the object's
  box grown by 10 % (width and height x 1.1 about the centre). Boxes nest (a chair inside
  the back wall's box), so a segment on several objects goes to the one holding the largest
  share of its pixels, ties (within 5 points) to the smallest box: the most specific one;
* an object is *found* when a segment is on it; its label is that of its largest segment;
* furniture (every class but ``other``) is scored right / wrong / unlabelled (unfound counts
  as unlabelled); objects with ``certain: false`` count for *found* only;
* a label (furniture or stairs) on an ``other`` object is a false label;
* extra pieces: segments on a found object beyond the first, per found object;
* stairs false alarm: a frame whose object list has no stairs but a segment labelled stairs.

Rendered rooms: procedural rooms of held-out furniture styles (and stairs up and down)
rendered with the Kinect v1, Kinect v2 and RealSense sensor models; the same rules with
the instance truth instead of boxes (a segment is on the object holding at least half of
its pixels). An object counts when at least MIN_VISIBLE_PX of its pixels have a reading
and its visible centre lies in the pin area's 0.8-4.0 m: the pipeline cannot draw more.

``--pits N``: N pit rooms (benchmarks/ground_rooms.py's pit_room: a drop 0.3-1.2 m deep
ahead, no stairs, seeds --seed + 500 + i), the frames on which a stairs label is a false
alarm: a stairwell's treads are looked for in every hole.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

FURNITURE = ("sit", "put_on", "put_in", "bathtub", "toilet", "stairs_up", "stairs_down")
STAIRS = ("stairs_up", "stairs_down")
GROW = 0.10  # issue #11 item 7: the object's box grown by 10 %
ON_SHARE = 0.5  # issue #11 item 7: at least half of the segment's pixels
TIE = 0.05  # nested boxes: shares this close count as a tie, broken by the smaller box
# a rendered object needs this many pixels with a reading to count (an assumption: the
# features stage drops segments of fewer points, see FeatureThresholds.min_points)
MIN_VISIBLE_PX = 400
DEFAULT_REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"


@dataclass
class ObjectScore:
    frame: str
    name: str
    cls: str
    certain: bool
    found: bool
    label: str | None
    pieces: int
    reason: str | None = None  # label_reason of its largest segment, when scene.json gives one
    raw_label: str | None = None  # the network's best class for that segment, drawn or not
    prob: float | None = None  # and its probability

    @property
    def furniture(self) -> bool:
        return self.cls != "other"

    @property
    def outcome(self) -> str:
        if self.label is None or not self.found:
            return "unlabelled"
        return "right" if self.label == self.cls else "wrong"


@dataclass
class FrameScore:
    frame: str
    kind: str  # "real" or the rendered room's sensor
    has_stairs: bool
    objects: list[ObjectScore] = field(default_factory=list)
    stairs_segments: int = 0  # segments labelled stairs
    stray_segments: int = 0  # segments on no listed object (rendered: on the floor or nothing)
    ms: float = 0.0


def assign_segments(seg_img: np.ndarray, masks: list[np.ndarray], areas: list[float]) -> dict[int, int]:
    """Segment id -> index of the object it is on (only segments on some object)."""
    out: dict[int, int] = {}
    ids, counts = np.unique(seg_img[seg_img > 0], return_counts=True)
    for sid, n in zip(ids.tolist(), counts.tolist(), strict=True):
        pix = seg_img == sid
        cands = [(float(np.count_nonzero(pix & m)) / n, areas[j], j) for j, m in enumerate(masks)]
        cands = [c for c in cands if c[0] >= ON_SHARE]
        if cands:
            top = max(c[0] for c in cands)
            out[sid - 1] = min((c for c in cands if c[0] >= top - TIE), key=lambda c: c[1])[2]
    return out


def score_objects(frame: str, scene: dict, seg_img: np.ndarray, objects: list[dict],
                  masks: list[np.ndarray]) -> tuple[list[ObjectScore], int]:
    """Score each listed object against the scene's segments; also count segments on none."""
    areas = [float(m.sum()) for m in masks]
    on = assign_segments(seg_img, masks, areas)
    segs = {s["id"]: s for s in scene["segments"]}
    sizes = {sid: int(np.count_nonzero(seg_img == sid + 1)) for sid in segs}
    by_obj: dict[int, list[int]] = defaultdict(list)
    for sid, j in on.items():
        by_obj[j].append(sid)
    out = []
    for j, o in enumerate(objects):
        mine = sorted(by_obj.get(j, []), key=lambda s: -sizes[s])
        top = segs[mine[0]] if mine else None
        out.append(ObjectScore(
            frame=frame, name=o.get("name", o["class"]), cls=o["class"], certain=bool(o.get("certain", True)),
            found=bool(mine), label=None if top is None else top["label"], pieces=len(mine),
            reason=None if top is None else top.get("label_reason"),
            raw_label=None if top is None else top.get("raw_label"),
            prob=None if top is None or top.get("prob") is None else round(float(top["prob"]), 3),
        ))
    stray = sum(1 for sid in segs if sid not in on)
    return out, stray


def box_mask(shape: tuple[int, int], box: list[float]) -> np.ndarray:
    h, w = shape
    x0, y0, x1, y1 = (float(v) for v in box)
    gx, gy = GROW / 2 * (x1 - x0), GROW / 2 * (y1 - y0)
    m = np.zeros((h, w), dtype=bool)
    m[max(0, int(np.floor(y0 - gy))): min(h, int(np.ceil(y1 + gy)) + 1),
      max(0, int(np.floor(x0 - gx))): min(w, int(np.ceil(x1 + gx)) + 1)] = True
    return m


def run_real(root: Path, pipe_kwargs: dict) -> list[FrameScore]:
    from semsynth.io.outputs import segment_image
    from semsynth.perception.camera import Camera
    from semsynth.pipeline import Pipeline

    if not root.exists():
        print(f"real frames: {root} not found, skipped", file=sys.stderr)
        return []
    out = []
    for folder in sorted(p for p in root.iterdir() if (p / "frame.json").exists()):
        info = json.loads((folder / "frame.json").read_text())
        cam = Camera.from_yaml(folder / "camera.yaml")
        pipe = Pipeline(camera=cam, **pipe_kwargs)
        t = time.perf_counter()
        res = pipe.run(folder / "depth.png", name=folder.name)
        ms = (time.perf_counter() - t) * 1000
        seg = segment_image(res)
        masks = [box_mask(seg.shape, o["box"]) for o in info["objects"]]
        objs, stray = score_objects(folder.name, res.scene, seg, info["objects"], masks)
        has_stairs = bool(info.get("has_stairs")) or any(o["class"] in STAIRS for o in info["objects"])
        n_stairs = sum(1 for s in res.scene["segments"] if s["label"] in STAIRS)
        out.append(FrameScore(folder.name, "real", has_stairs, objs, n_stairs, stray, ms))
    return out


ROOM_SENSORS = ("kinect1", "kinect2", "realsense_d435")


def rendered_rooms(n: int, seed0: int = 910_000, styles: str = "held_out"):
    """Held-out rendered rooms: (name, depth, RenderedFrame, scene spec), a third with stairs.

    ``styles``: the furniture style split (semsynth.sim.scene.STYLE_SPLITS); benchmarks/fusion_head.py
    draws its training and validation scenes from the same generator in other splits and seeds.

    A frame without one reading is left out, with a line on stderr: the camera stands closer
    to a piece than the sensor's range (room 1320039: a wardrobe's side 0.17 m ahead fills the
    view), nothing is there to score, and the pipeline refuses such a frame (InputError)."""
    for i in range(n):
        room = rendered_room(i, seed0, styles)
        if not np.isfinite(room[3].depth).any():
            print(f"{room[0]}: left out, the frame has no reading (the camera faces a piece nearer than "
                  "the sensor's range)", file=sys.stderr)
            continue
        yield room


def rendered_room(i: int, seed0: int = 910_000, styles: str = "held_out"):
    """The i-th room of :func:`rendered_rooms`."""
    from semsynth.sim import make_scene, render_worn

    kinds = ("furniture", "furniture", "stairs_up", "furniture", "stairs_down", "furniture")
    seed = seed0 + i
    kind = kinds[i % len(kinds)]
    sensor = ROOM_SENSORS[(i + i // len(kinds)) % len(ROOM_SENSORS)]  # every kind with every sensor
    spec = make_scene(seed, kind=kind, furniture=True, styles=styles)
    cam, frame = render_worn(spec, sensor, seed)
    return f"{kind}_{seed}_{sensor}", sensor, cam, frame, spec


def room_truth(spec, frame) -> tuple[list[dict], list[np.ndarray]]:
    """Listed objects of a rendered room (visible enough, in the view field) and their masks."""
    objects, masks = [], []
    for t in frame.objects:
        z = float(t.visible_centroid_m[2]) if np.isfinite(t.visible_centroid_m[2]) else np.nan
        if t.n_valid < MIN_VISIBLE_PX or not (0.8 <= z <= 4.0):
            continue
        if t.kind in ("stairs_up", "stairs_down"):
            cls = t.kind
        elif t.semantic is not None:
            cls = str(t.semantic)
        else:
            cls = "other"  # walls, boxes
        objects.append({"class": cls, "name": f"{t.kind}#{t.index}", "certain": True})
        masks.append(frame.instance == t.index)
    return objects, masks


def run_pits(n: int, pipe_kwargs: dict, seed0: int) -> list[str]:
    """The pit rooms (no stairs) on which some segment is labelled stairs."""
    from ground_rooms import pit_room

    from semsynth.pipeline import Pipeline

    pipes: dict[str, Pipeline] = {}
    alarms = []
    for i in range(n):
        name, sensor, cam, frame, _ = pit_room(i, seed0)
        if sensor not in pipes:
            pipes[sensor] = Pipeline(camera=cam, **pipe_kwargs)
        res = pipes[sensor].run(frame.depth, name=name)
        if any(s["label"] in STAIRS for s in res.scene["segments"]):
            alarms.append(name)
    return alarms


def run_rooms(n: int, pipe_kwargs: dict, seed0: int = 910_000) -> list[FrameScore]:
    from semsynth.io.outputs import segment_image
    from semsynth.pipeline import Pipeline

    pipes: dict[str, Pipeline] = {}
    out = []
    for name, sensor, cam, frame, spec in rendered_rooms(n, seed0):
        if sensor not in pipes:
            pipes[sensor] = Pipeline(camera=cam, **pipe_kwargs)
        t = time.perf_counter()
        res = pipes[sensor].run(frame.depth, name=name)
        ms = (time.perf_counter() - t) * 1000
        seg = segment_image(res)
        objects, masks = room_truth(spec, frame)
        objs, stray = score_objects(name, res.scene, seg, objects, masks)
        has_stairs = any(o.kind in STAIRS for o in spec.objects)
        n_stairs = sum(1 for s in res.scene["segments"] if s["label"] in STAIRS)
        out.append(FrameScore(name, sensor, has_stairs, objs, n_stairs, stray, ms))
    return out


def pct(a: int, b: int) -> float | None:
    return None if b == 0 else 100.0 * a / b


def summarise(frames: list[FrameScore]) -> dict:
    """Totals, per frame and per class: found / right / wrong / unlabelled and the rest."""

    def block(objs: list[ObjectScore]) -> dict:
        furn = [o for o in objs if o.furniture]
        sure = [o for o in furn if o.certain]
        other = [o for o in objs if not o.furniture]
        found = [o for o in furn if o.found]
        return {
            "furniture": len(furn),
            "found_pct": pct(sum(o.found for o in furn), len(furn)),
            "scored": len(sure),
            "right_pct": pct(sum(o.outcome == "right" for o in sure), len(sure)),
            "wrong_pct": pct(sum(o.outcome == "wrong" for o in sure), len(sure)),
            "unlabelled_pct": pct(sum(o.outcome == "unlabelled" for o in sure), len(sure)),
            "extra_pieces": None if not found else sum(o.pieces - 1 for o in found) / len(found),
            "other": len(other),
            "false_label_on_other_pct": pct(sum(o.found and o.label is not None for o in other), len(other)),
        }

    all_objs = [o for f in frames for o in f.objects]
    total = block(all_objs)
    no_stairs = [f for f in frames if not f.has_stairs]
    total["stairs_false_alarm_frames"] = sum(f.stairs_segments > 0 for f in no_stairs)
    total["frames_without_stairs"] = len(no_stairs)
    flights = [o for o in all_objs if o.cls in STAIRS and o.certain]
    total["stairs_flights"] = len(flights)
    total["stairs_labelled_right"] = sum(o.outcome == "right" for o in flights)
    total["stray_segments_per_frame"] = statistics.mean(f.stray_segments for f in frames) if frames else None
    per_frame = {f.frame: {**block(f.objects), "stairs_segments": f.stairs_segments, "has_stairs": f.has_stairs,
                           "stray_segments": f.stray_segments, "ms": round(f.ms, 1)} for f in frames}
    classes = sorted({o.cls for o in all_objs})
    per_class = {c: block([o for o in all_objs if o.cls == c]) for c in classes}
    reasons: dict[str, int] = defaultdict(int)
    for o in all_objs:
        if o.furniture and o.certain and o.outcome == "unlabelled":
            reasons[o.reason or ("not_found" if not o.found else "unknown")] += 1
    # of those under the threshold, how many the network's best class had right: what a
    # lower threshold could gain (and the rest what it would draw wrong)
    total["below_threshold_best_right"] = sum(
        o.furniture and o.certain and o.outcome == "unlabelled" and o.reason == "below_threshold"
        and _best_right(o) for o in all_objs)
    return {"total": total, "per_frame": per_frame, "per_class": per_class, "unlabelled_why": dict(reasons),
            "objects": [asdict(o) | {"outcome": o.outcome} for o in all_objs]}


def _best_right(o: ObjectScore) -> bool:
    """The network's best class (raw_label, one "stairs" for both directions) is the object's."""
    return o.raw_label == ("stairs" if o.cls in STAIRS else o.cls)


def _f(v, digits=0) -> str:
    if v is None:
        return "-"
    return f"{v:.{digits}f}"


def diagnosis_args(doc: str, argv: list[str] | None) -> argparse.Namespace:
    """The command line of the per-room diagnoses (lost.py, unlabelled.py, missed_flights.py):
    ``--rooms``, ``--seed`` (default 940000, a design set), ``--markdown``, ``--json``; one
    torch thread, as the benchmarks run."""
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("--rooms", type=int, default=60)
    ap.add_argument("--seed", type=int, default=940_000, help="first room's seed (940000: a design set)")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--json", type=Path)
    return ap.parse_args(argv)


def write_json(path: Path | None, report: dict) -> None:
    """``report`` as indented JSON at ``path`` (its folder made), nothing when None."""
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=1))


def grid(head: list[str], body: list[list[str]], markdown: bool) -> list[str]:
    """The lines of one table: markdown, or plain columns padded to their widest cell (the
    scoring scripts beside this one print theirs the same way)."""
    if markdown:
        return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in body]
    w = [max(len(str(x)) for x in col) for col in zip(head, *body, strict=True)]
    return ["  ".join(str(x).ljust(n) for x, n in zip(r, w, strict=True)).rstrip() for r in (head, *body)]


def table(title: str, summary: dict, markdown: bool) -> str:
    cols = ["", "furniture", "found %", "right %", "wrong %", "unlab. %", "extra pieces", "other",
            "label on other %", "stairs segs"]
    rows = []
    for name, b in summary["per_frame"].items():
        rows.append([name, str(b["furniture"]), _f(b["found_pct"]), _f(b["right_pct"]), _f(b["wrong_pct"]),
                     _f(b["unlabelled_pct"]), _f(b["extra_pieces"], 2), str(b["other"]),
                     _f(b["false_label_on_other_pct"]), f"{b['stairs_segments']}{' (has stairs)' if b['has_stairs'] else ''}"])
    t = summary["total"]
    rows.append(["**all**" if markdown else "ALL", str(t["furniture"]), _f(t["found_pct"]), _f(t["right_pct"]),
                 _f(t["wrong_pct"]), _f(t["unlabelled_pct"]), _f(t["extra_pieces"], 2), str(t["other"]),
                 _f(t["false_label_on_other_pct"]),
                 f"false alarms on {t['stairs_false_alarm_frames']}/{t['frames_without_stairs']} frames"])
    crow = []
    for c, b in summary["per_class"].items():
        crow.append([c, str(b["furniture"] or b["other"]), _f(b["found_pct"]), _f(b["right_pct"]), _f(b["wrong_pct"]),
                     _f(b["unlabelled_pct"]), _f(b["extra_pieces"], 2), "", _f(b["false_label_on_other_pct"]), ""])
    lines = [f"### {title}" if markdown else title, ""]
    for head, body in ((["frame"] + cols[1:], rows), (["class", "objects"] + cols[2:], crow)):
        lines += grid(head, body, markdown)
        lines.append("")
    worst_f = sorted(((b["right_pct"] if b["right_pct"] is not None else 101, n)
                      for n, b in summary["per_frame"].items() if b["scored"]))[:3]
    worst_c = sorted(((b["right_pct"] if b["right_pct"] is not None else 101, c)
                      for c, b in summary["per_class"].items() if c != "other" and b["scored"]))[:3]
    lines.append("worst frames (right %): " + ", ".join(f"{n} {v:.0f}" for v, n in worst_f))
    lines.append("worst classes (right %): " + ", ".join(f"{c} {v:.0f}" for v, c in worst_c))
    if t["stairs_flights"]:
        lines.append(f"stairs flights labelled with their direction: {t['stairs_labelled_right']}/{t['stairs_flights']}")
    if summary["unlabelled_why"]:
        lines.append("unlabelled furniture, why: " + ", ".join(f"{k} {v}" for k, v in sorted(summary["unlabelled_why"].items()))
                     + f" (under the threshold with the best class right: {t['below_threshold_best_right']})")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--real", type=Path, default=DEFAULT_REAL, help="folder of real frames (frame.json each)")
    ap.add_argument("--rooms", type=int, default=30, help="held-out rendered rooms (0: none)")
    ap.add_argument("--pits", type=int, default=0, help="pit rooms (no stairs) for stairs false alarms")
    ap.add_argument("--seed", type=int, default=910_000, help="first rendered room's seed (910000: the table's)")
    ap.add_argument("--no-classify", action="store_true", help="geometry only (everything unlabelled)")
    ap.add_argument("--no-merge", action="store_true", help="keep the segmentation's pieces (no whole-object merge)")
    ap.add_argument("--markdown", action="store_true", help="print Markdown tables")
    ap.add_argument("--json", type=Path, help="write the full results here")
    ap.add_argument("--fusion", help="classifier's fusion head: 'on' (the shipped one), 'off', or a head file "
                                     "(default: as load_default ships it)")
    ap.add_argument("--weights", type=Path, help="classifier weights or a training checkpoint to score instead "
                                                 "of the shipped ones (with --fusion: a head file or off)")
    ap.add_argument("--threshold", type=float, help="the pipeline's probability threshold (default: the "
                                                   "classifier's calibrated one, else the paper's 0.85)")
    args = ap.parse_args(argv)
    kw: dict = dict(classifier=None if args.no_classify else "default")
    if args.threshold is not None:
        kw["prob_threshold"] = args.threshold
    if (args.fusion is not None or args.weights is not None) and not args.no_classify:
        from semsynth.learning.classify import load, load_default

        choice = {"on": True, "off": False, None: None}.get(args.fusion, args.fusion)
        kw["classifier"] = (load(args.weights, fusion=choice) if args.weights is not None else
                            load_default(fusion=choice))
    if args.no_merge:
        kw["merge"] = False
    out = {}
    real = run_real(args.real, kw)
    if real:
        out["real"] = summarise(real)
        print(table(f"Real frames ({len(real)}, {args.real.name}/)", out["real"], args.markdown))
    if args.rooms > 0:
        rooms = run_rooms(args.rooms, kw, args.seed)
        out["rooms"] = summarise(rooms)
        print(table(f"Held-out rendered rooms ({len(rooms)}: held-out furniture styles, "
                    f"sensors {', '.join(ROOM_SENSORS)})", out["rooms"], args.markdown))
    if args.pits > 0:
        alarms = run_pits(args.pits, kw, args.seed)
        out["pits"] = {"rooms": args.pits, "stairs_false_alarm_frames": alarms}
        print(f"pit rooms (seeds {args.seed + 500}-{args.seed + 500 + args.pits - 1}): stairs false alarms on "
              f"{len(alarms)}/{args.pits} frames" + (f" ({', '.join(alarms)})" if alarms else ""))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())

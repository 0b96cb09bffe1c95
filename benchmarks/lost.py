"""Why furniture is lost: each object not found or labelled wrong on rendered rooms, and its cause.

    OMP_NUM_THREADS=1 python benchmarks/lost.py [--rooms 60] [--seed 940000] [--markdown] [--json OUT]

For every furniture object of benchmarks/real_frames.py's rendered rooms (its scoring:
found, right, wrong) that is *not found*, the cause, from the segment holding the most of
its pixels with a reading:

* ``joined``: that segment holds at least JOINED_SHARE of them and is on another object
  (``joined: furniture``, ``joined: other``: a wall, a box) or on none (``joined: no
  owner``: no object holds half of it). Its stage: ``merge`` when the pipeline without the
  merge (``Pipeline(merge=False)``: segment() and the features' drops alone) finds the
  object, ``segment`` when the join is there already;
* ``not occupied``: under half of those pixels are occupied (the ground stage took them
  for floor, they lie outside the range, or no ground was found: nothing is placed);
* ``unsegmented``: occupied, but not held by any scene segment to JOINED_SHARE: its
  pieces fell under segment()'s ``min_pixels``, or the features or the pin area dropped them.

For an object labelled *wrong*: ``mixed`` when its largest segment (the one its label comes
from) holds under PURE of its pixels on the object, with the same stage test (the
unmerged largest segment pure: ``merge``), else ``clean``: the network's answer on the
object's own points. It answers how many losses a split of joined segments could win back.
"""

from __future__ import annotations

import os
import sys
from collections import Counter
from dataclasses import asdict, dataclass

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import real_frames as rf  # noqa: E402  (benchmarks/ is the script's own folder on sys.path)

# a quarter of the object's read pixels in one segment: less is the object spread over
# several segments or in none (assumed; measured on rooms 910000, 920000 and 940000-980000,
# 60 each: the one joined object lies 0.77 in its host's segment, the 43 others not found
# 0.0 in any segment)
JOINED_SHARE = 0.25
# a segment 80 % on its object is the object with a few stray points (a floor edge, a
# neighbour's corner); less holds another object in earnest (assumed)
PURE = 0.8


@dataclass
class Lost:
    room: str
    name: str
    cls: str
    outcome: str  # "not found" or "wrong"
    cause: str  # joined: furniture / other / no owner, not occupied, unsegmented, mixed, clean
    stage: str | None  # joins and mixed segments: "segment" or "merge"
    share: float  # not found: the read pixels in the segment holding most of them; wrong: purity
    host: str | None  # not found and joined: the object the segment is on


def _top_segment(seg: np.ndarray, px: np.ndarray) -> tuple[int, float]:
    """The scene segment (image value, > 0) holding most of the pixels ``px``, and its share."""
    vals = seg[px]
    vals = vals[vals > 0]
    n = max(1, int(np.count_nonzero(px)))
    if vals.size == 0:
        return 0, 0.0
    ids, cnt = np.unique(vals, return_counts=True)
    k = int(np.argmax(cnt))
    return int(ids[k]), float(cnt[k]) / n


def _found(seg: np.ndarray, masks: list[np.ndarray], areas: list[float]) -> dict[int, list[int]]:
    """Object index -> the segment image values on it (real_frames' rule)."""
    out: dict[int, list[int]] = {}
    for sid, j in rf.assign_segments(seg, masks, areas).items():
        out.setdefault(j, []).append(sid + 1)
    return out


def _purity(seg: np.ndarray, value: int, mask: np.ndarray) -> float:
    px = seg == value
    return float(np.count_nonzero(px & mask)) / max(1, int(np.count_nonzero(px)))


def explain(room: str, objects: list[dict], masks: list[np.ndarray], scores: list, seg: np.ndarray,
            unmerged: np.ndarray, occupied: np.ndarray, read: np.ndarray) -> list[Lost]:
    """The lost furniture of one room. ``seg`` / ``unmerged``: segment images (0 none, id + 1)
    of the pipeline with and without the merge; ``scores``: real_frames.score_objects on ``seg``."""
    areas = [float(m.sum()) for m in masks]
    on, on_un = _found(seg, masks, areas), _found(unmerged, masks, areas)
    owner = {v: j for j, vs in on.items() for v in vs}
    out = []
    for j, (o, s) in enumerate(zip(objects, scores, strict=True)):
        if not s.furniture:
            continue
        if s.found and s.outcome == "wrong":
            top = max(on[j], key=lambda v: int(np.count_nonzero(seg == v)))
            purity = _purity(seg, top, masks[j])
            cause, stage = "clean", None
            if purity < PURE:
                cause = "mixed"
                top_un = max(on_un.get(j, [0]), key=lambda v: int(np.count_nonzero(unmerged == v)))
                stage = "merge" if top_un and _purity(unmerged, top_un, masks[j]) >= PURE else "segment"
            out.append(Lost(room, o["name"], o["class"], "wrong", cause, stage, round(purity, 3), None))
        elif not s.found:
            px = masks[j] & read
            value, share = _top_segment(seg, px)
            host, stage = None, None
            if share >= JOINED_SHARE:
                k = owner.get(value)
                cause = ("joined: no owner" if k is None else
                         "joined: other" if objects[k]["class"] == "other" else "joined: furniture")
                host = None if k is None else objects[k]["name"]
                stage = "merge" if j in on_un else "segment"
            elif np.count_nonzero(px & occupied) * 2 < np.count_nonzero(px):
                cause = "not occupied"
            else:
                cause = "unsegmented"
            out.append(Lost(room, o["name"], o["class"], "not found", cause, stage, round(share, 3), host))
    return out


def lost_in_rooms(n: int, seed0: int) -> tuple[list[Lost], int]:
    """The lost furniture of ``n`` rendered rooms from ``seed0``, and how many furniture objects they list."""
    from semsynth.io.outputs import segment_image
    from semsynth.pipeline import Pipeline

    pipes: dict[tuple[str, bool], Pipeline] = {}
    out, listed = [], 0
    for name, sensor, cam, frame, spec in rf.rendered_rooms(n, seed0):
        for merge in (True, False):
            if (sensor, merge) not in pipes:
                pipes[(sensor, merge)] = Pipeline(camera=cam, merge=merge)
        res = pipes[(sensor, True)].run(frame.depth, name=name)
        seg = segment_image(res).astype(np.int32)
        unmerged = segment_image(pipes[(sensor, False)].run(frame.depth, name=name)).astype(np.int32)
        objects, masks = rf.room_truth(spec, frame)
        scores, _ = rf.score_objects(name, res.scene, seg, objects, masks)
        listed += sum(s.furniture for s in scores)
        occupied = res.ground.occupied() if res.ground.pose is not None else np.zeros(seg.shape, dtype=bool)
        if occupied.shape != seg.shape:  # the stages ran on every step-th pixel
            step = int(res.scene["camera"].get("step", 1))
            occupied = np.repeat(np.repeat(occupied, step, axis=0), step, axis=1)[: seg.shape[0], : seg.shape[1]]
        out += explain(name, objects, masks, scores, seg, unmerged, occupied, np.isfinite(frame.depth))
    return out, listed


def summarise(rows: list[Lost]) -> list[dict]:
    counts = Counter((r.outcome, r.cause, r.stage) for r in rows)
    return [{"outcome": k[0], "cause": k[1], "stage": k[2], "objects": v,
             "examples": [f"{r.room}:{r.name}" + (f" in {r.host}" if r.host else "") for r in rows
                          if (r.outcome, r.cause, r.stage) == k][:3]}
            for k, v in sorted(counts.items(), key=lambda kv: (kv[0][0], -kv[1], kv[0][1], str(kv[0][2])))]


def table(summary: list[dict], markdown: bool) -> str:
    head = ["outcome", "cause", "stage", "objects", "examples"]
    body = [[s["outcome"], s["cause"], s["stage"] or "-", str(s["objects"]), ", ".join(s["examples"])]
            for s in summary]
    return "\n".join(rf.grid(head, body, markdown)) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = rf.diagnosis_args(__doc__, argv)
    rows, listed = lost_in_rooms(args.rooms, args.seed)
    summary = summarise(rows)
    print(f"lost furniture, {args.rooms} rooms from seed {args.seed}: {len(rows)} of {listed} listed")
    print(table(summary, args.markdown))
    rf.write_json(args.json, {"listed": listed, "summary": summary,
                              "objects": [asdict(r) for r in rows]})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Why furniture goes unlabelled: the segments behind each outcome on rendered rooms.

    OMP_NUM_THREADS=1 python benchmarks/unlabelled.py [--rooms 60] [--seed 940000] [--markdown] [--json OUT]

For every found furniture object of benchmarks/real_frames.py's rendered rooms (stairs
left out: their label hangs on treads), its largest segment (the one real_frames.py takes
its label from) is described by:

* purity: the share of the segment's pixels that lie on the object (1: nothing else in it,
  so a wrong or missing label is not a merge with a neighbour);
* cover: the share of the object's pixels with a reading that the segment holds (a low
  cover: the object came out in pieces, or mostly outside the pin area);
* pixels and range: the segment's pixel count and its centroid's distance along the floor.

Grouped by class and outcome (right / wrong / unlabelled), medians with the least beside
them. It answers whether unlabelled objects are merged, cut, or seen from far with few
points: a question for the segmentation in the first two cases, for the classifier in the
last.
"""

from __future__ import annotations

import os
import statistics
import sys
from collections import defaultdict
from dataclasses import asdict, dataclass

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import real_frames as rf  # noqa: E402  (benchmarks/ is the script's own folder on sys.path)


@dataclass
class Described:
    room: str
    cls: str
    outcome: str
    purity: float
    cover: float
    pixels: int
    range_m: float
    prob: float | None


def describe_rooms(n: int, seed0: int) -> list[Described]:
    from semsynth.io.outputs import segment_image
    from semsynth.pipeline import Pipeline

    pipes: dict[str, Pipeline] = {}
    out = []
    for name, sensor, cam, frame, spec in rf.rendered_rooms(n, seed0):
        if sensor not in pipes:
            pipes[sensor] = Pipeline(camera=cam)
        res = pipes[sensor].run(frame.depth, name=name)
        seg = segment_image(res)
        objects, masks = rf.room_truth(spec, frame)
        scores, _ = rf.score_objects(name, res.scene, seg, objects, masks)
        on = rf.assign_segments(seg, masks, [float(m.sum()) for m in masks])
        centre = {s["id"]: s["centroid_m"] for s in res.scene["segments"]}
        read = np.isfinite(frame.depth)
        for j, (mask, score) in enumerate(zip(masks, scores, strict=True)):
            if not score.furniture or score.cls in rf.STAIRS or not score.found or not score.certain:
                continue
            sizes = {sid: int(np.count_nonzero(seg == sid + 1)) for sid, k in on.items() if k == j}
            top = max(sizes, key=sizes.get)
            px = seg == top + 1
            mine = int(np.count_nonzero(px & mask))
            x, _, z = centre[top]
            out.append(Described(name, score.cls, score.outcome, mine / sizes[top],
                                 mine / max(1, int(np.count_nonzero(mask & read))), sizes[top],
                                 float(np.hypot(x, z)), score.prob))
    return out


def summarise(rows: list[Described]) -> list[dict]:
    groups: dict[tuple[str, str], list[Described]] = defaultdict(list)
    for r in rows:
        groups[(r.cls, r.outcome)].append(r)
    out = []
    for (cls, outcome), g in sorted(groups.items()):
        line = {"class": cls, "outcome": outcome, "objects": len(g)}
        for key in ("purity", "cover", "pixels", "range_m"):
            v = [getattr(r, key) for r in g]
            line[key] = statistics.median(v)
            line[key + "_least"] = min(v)
        out.append(line)
    return out


def table(summary: list[dict], markdown: bool) -> str:
    head = ["class", "outcome", "objects", "purity", "cover", "pixels", "range m"]
    body = [[s["class"], s["outcome"], str(s["objects"]), f"{s['purity']:.2f} ({s['purity_least']:.2f})",
             f"{s['cover']:.2f} ({s['cover_least']:.2f})", f"{s['pixels']:.0f} ({s['pixels_least']})",
             f"{s['range_m']:.2f}"] for s in summary]
    return "\n".join(rf.grid(head, body, markdown)) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = rf.diagnosis_args(__doc__, argv)
    rows = describe_rooms(args.rooms, args.seed)
    summary = summarise(rows)
    print(f"largest segment of each found furniture object, {args.rooms} rooms from seed {args.seed}: "
          "median (least)")
    print(table(summary, args.markdown))
    rf.write_json(args.json, {"summary": summary, "objects": [asdict(r) for r in rows]})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Why a stair flight is missed: each flight of the rendered rooms not labelled with its direction, and its pieces.

    OMP_NUM_THREADS=1 python benchmarks/missed_flights.py [--rooms 60] [--seed 940000] [--markdown] [--json OUT]

For every stairs object of benchmarks/real_frames.py's rendered rooms that its scoring does
not count right (an object's label is that of its largest segment), the cause:

* ``not found``: no segment lies on it;
* ``wrong``: its largest piece carries another label (furniture, or the other direction),
  whatever its smaller pieces show;
* ``drawn on a smaller piece``: its largest piece is unlabelled, a smaller one is labelled
  with its direction (a flight in pieces that the merge did not join);
* ``sure, not drawn``: no piece drawn, one the network is sure is stairs (p >= the
  threshold) left unlabelled: no first step seen, and its foot in view or the network
  under the hidden-foot rule's bar (pipeline.HIDDEN_FOOT_SHARE, HIDDEN_FOOT_MIN_P);
* ``unsure``: no piece drawn and none the network is sure is stairs.

Each piece (segments on the object, by real_frames' rule) is listed with its label,
label_reason, the network's answer and p(stairs), its treads' verdict
(perception.stairs.find_treads) and the share of its columns a nearer segment hides
(perception.occlusion.hidden_foot_share). This is what the README's list of missed flights
is read from.
"""

from __future__ import annotations

import os
import sys
from collections import Counter
from dataclasses import asdict, dataclass, field

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import real_frames as rf  # noqa: E402  (benchmarks/ is the script's own folder on sys.path)

STAIRS = rf.STAIRS  # the flight classes, as real_frames scores them


@dataclass
class Piece:
    segment: int
    pixels: int
    label: str | None
    reason: str | None
    raw_label: str | None
    prob: float | None
    p_stairs: float | None
    treads: str  # find_treads' verdict on its points ("flight", or why not)
    hidden_foot: float


@dataclass
class Missed:
    room: str
    name: str
    cls: str
    cause: str
    pieces: list[Piece] = field(default_factory=list)


def cause_of(cls: str, pieces: list[Piece], threshold: float) -> str | None:
    """The cause (see the module docstring) for a flight of class ``cls`` with these pieces,
    largest first; None when the flight is labelled right."""
    if not pieces:
        return "not found"
    top = pieces[0]
    if top.label == cls:
        return None
    if top.label is not None:
        return "wrong"
    if any(p.label == cls for p in pieces):
        return "drawn on a smaller piece"
    if any(p.raw_label == "stairs" and p.prob is not None and p.prob >= threshold for p in pieces):
        return "sure, not drawn"
    return "unsure"


def missed_in_room(name: str, cam, frame, spec, pipe) -> tuple[list[Missed], int]:
    """The missed flights of one rendered room (``pipe``: a Pipeline for its camera), and how
    many flights it lists (real_frames.room_truth: visible enough, in the view field)."""
    from semsynth.classes import SemanticClass
    from semsynth.io.outputs import segment_image
    from semsynth.perception.occlusion import hidden_foot_share
    from semsynth.perception.stairs import find_treads

    objects, masks = rf.room_truth(spec, frame)
    listed = sum(o["class"] in STAIRS for o in objects)
    if not listed:
        return [], 0
    res = pipe.run(frame.depth, name=name)
    seg = segment_image(res).astype(np.int32)
    on = rf.assign_segments(seg, masks, [float(m.sum()) for m in masks])
    grid = None
    if res.ground.pose is not None:
        grid = res.ground.pose.to_ground(pipe.work_camera.backproject(res.depth))
    out = []
    for j, o in enumerate(objects):
        if o["class"] not in STAIRS:
            continue
        pieces = []
        for sid in (s for s, k in on.items() if k == j):
            sd, lab, s = res.scene["segments"][sid], res.labels[sid], res.segments[sid]
            r = lab.prediction
            pieces.append(Piece(
                segment=sid, pixels=int(np.count_nonzero(seg == sid + 1)), label=sd["label"],
                reason=sd["label_reason"], raw_label=sd["raw_label"],
                prob=None if sd["prob"] is None else round(float(sd["prob"]), 3),
                p_stairs=None if r is None else round(float(r.probs.get(SemanticClass.STAIRS, 0.0)), 3),
                treads=find_treads(s.points, below_floor=o["class"] == "stairs_down").why,
                hidden_foot=0.0 if grid is None else round(hidden_foot_share(
                    grid, res.segmentation.labels, res.ground.mask, sid), 2),
            ))
        pieces.sort(key=lambda p: -p.pixels)
        cause = cause_of(o["class"], pieces, pipe.prob_threshold)
        if cause is not None:
            out.append(Missed(name, o["name"], o["class"], cause, pieces))
    return out, listed


def missed_in_rooms(n: int, seed0: int) -> tuple[list[Missed], int]:
    """The missed flights of ``n`` rendered rooms from ``seed0``, and how many flights they list."""
    from semsynth.pipeline import Pipeline

    pipes: dict[str, Pipeline] = {}
    out, flights = [], 0
    for name, sensor, cam, frame, spec in rf.rendered_rooms(n, seed0):
        if sensor not in pipes:
            pipes[sensor] = Pipeline(camera=cam)
        rows, listed = missed_in_room(name, cam, frame, spec, pipes[sensor])
        out, flights = out + rows, flights + listed
    return out, flights


def _piece(p: Piece) -> str:
    said = "-" if p.raw_label is None else f"{p.raw_label} {p.prob:.2f}"
    drawn = p.label or p.reason
    return f"{p.pixels} px {drawn} (network {said}, p(stairs) {p.p_stairs}; {p.treads}; hidden {p.hidden_foot:.2f})"


def table(rows: list[Missed], markdown: bool) -> str:
    head = ["room", "flight", "cause", "pieces, largest first"]
    body = [[r.room, r.name, r.cause, " / ".join(_piece(p) for p in r.pieces) or "-"] for r in rows]
    return "\n".join(rf.grid(head, body, markdown)) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = rf.diagnosis_args(__doc__, argv)
    rows, flights = missed_in_rooms(args.rooms, args.seed)
    causes = Counter(r.cause for r in rows)
    print(f"missed flights, {args.rooms} rooms from seed {args.seed}: {len(rows)} of {flights}"
          + "".join(f"; {k} {v}" for k, v in sorted(causes.items())))
    print(table(rows, args.markdown))
    rf.write_json(args.json, {"flights": flights, "causes": dict(causes),
                              "missed": [asdict(r) for r in rows]})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""benchmarks/lost.py: why furniture is not found or labelled wrong, and at which stage."""

import numpy as np
from conftest import benchmark_module

rf = benchmark_module("real_frames")  # what the script imports by name, as run from benchmarks/
lost = benchmark_module("lost")


def _room():
    """A 20 x 30 frame: a table (cols 0-9), a chair against it (cols 10-14), a stool (cols
    20-24), a wall (rows 15-19)."""
    shape = (20, 30)
    masks = [np.zeros(shape, bool) for _ in range(4)]
    masks[0][:15, :10] = True
    masks[1][:15, 10:15] = True
    masks[2][:15, 20:25] = True
    masks[3][15:, :] = True
    objects = [{"class": "put_on", "name": "table#1"}, {"class": "sit", "name": "chair#2"},
               {"class": "sit", "name": "stool#3"}, {"class": "other", "name": "wall#4"}]
    return shape, masks, objects


def _explain(seg, unmerged, labels, occupied=None):
    shape, masks, objects = _room()
    scene = {"segments": [{"id": k, "label": lab} for k, lab in enumerate(labels)]}
    scores, _ = rf.score_objects("room", scene, seg, objects, masks)
    occupied = np.ones(shape, bool) if occupied is None else occupied
    return lost.explain("room", objects, masks, scores, seg, unmerged, occupied, np.ones(shape, bool))


def test_a_chair_in_the_tables_segment_is_joined_and_its_stage_told_by_the_unmerged_segments():
    shape, masks, _ = _room()
    seg = np.zeros(shape, np.int32)
    seg[:15, :15] = 1  # table and chair in one segment: 2/3 on the table
    seg[15:, :] = 2  # the wall
    seg[:15, 20:25] = 3  # the stool alone
    split = seg.copy()
    split[:15, 10:15] = 4  # without the merge the chair has its own segment
    rows = _explain(seg, seg, ["put_on", None, "put_in", "sit"])
    assert [(r.name, r.outcome, r.cause, r.stage, r.host) for r in rows] == [
        ("chair#2", "not found", "joined: furniture", "segment", "table#1"),
        ("stool#3", "wrong", "clean", None, None)]  # labelled put_in on its own points
    assert rows[0].share == 1.0
    rows = _explain(seg, split, ["put_on", None, "sit", None, "sit"])
    assert [(r.name, r.cause, r.stage) for r in rows] == [("chair#2", "joined: furniture", "merge")]


def test_a_mixed_segment_makes_a_wrong_label_mixed_and_an_empty_object_unsegmented_or_unoccupied():
    shape, masks, _ = _room()
    seg = np.zeros(shape, np.int32)
    seg[:15, :15] = 1  # the table with the chair: purity 2/3, labelled sit
    occupied = np.ones(shape, bool)
    occupied[:, 20:23] = False  # 3 of the stool's 5 columns read as floor
    rows = _explain(seg, seg, ["sit"], occupied)
    got = {r.name: (r.outcome, r.cause, r.stage) for r in rows}
    assert got == {"table#1": ("wrong", "mixed", "segment"), "chair#2": ("not found", "joined: furniture", "segment"),
                   "stool#3": ("not found", "not occupied", None)}
    assert abs(next(r.share for r in rows if r.name == "table#1") - 2 / 3) < 1e-3
    rows = _explain(seg, seg, ["sit"])
    assert {r.name: r.cause for r in rows}["stool#3"] == "unsegmented"
    text = lost.table(lost.summarise(rows), markdown=True)
    assert text.count("\n") == len(lost.summarise(rows)) + 2 and "joined: furniture" in text


def test_rendered_rooms_every_lost_object_is_one_the_scoring_calls_lost():
    rows, listed = lost.lost_in_rooms(3, 920_036)  # rooms 36-38 of the 920000 set
    assert listed >= len(rows)
    for r in rows:
        assert r.outcome in ("not found", "wrong") and 0.0 <= r.share <= 1.0
        assert (r.stage is not None) == (r.cause.startswith("joined") or r.cause == "mixed")

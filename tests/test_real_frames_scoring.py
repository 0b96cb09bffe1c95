"""benchmarks/real_frames.py scores as issue #11 item 7 says: the rules checked on small
segment images made by hand, where the right answer can be counted on one's fingers."""

import numpy as np
import pytest
from conftest import benchmark_module

rf = benchmark_module("real_frames")


def _scene(*segments):
    """A scene dict of (id, label, label_reason, raw_label, prob) segments."""
    return {"segments": [{"id": i, "label": lab, "label_reason": why, "raw_label": raw, "prob": p}
                         for i, lab, why, raw, p in segments]}


def test_box_is_grown_by_ten_percent_and_clipped_to_the_image():
    m = rf.box_mask((100, 100), [20, 30, 40, 70])  # 20 wide, 40 tall: 1 and 2 pixels more a side
    rows, cols = np.nonzero(m)
    assert (cols.min(), cols.max()) == (19, 41) and (rows.min(), rows.max()) == (28, 72)
    edge = rf.box_mask((50, 50), [0, 0, 49, 49])
    assert edge.all()


def test_a_segment_is_on_the_object_holding_half_its_pixels_the_smallest_box_on_a_tie():
    seg = np.zeros((10, 24), dtype=np.uint16)
    seg[2:6, 2:8] = 1  # segment 0: wholly inside both the wall's and the chair's box
    seg[2:6, 12:18] = 2  # segment 1: 3 of its 6 columns (half) in the wall's box, on it
    seg[8, 11:21] = 3  # segment 2: 4 of 10 pixels in the wall's box (under half), on nothing
    wall = np.zeros_like(seg, dtype=bool)
    wall[:, :15] = True
    chair = np.zeros_like(wall)
    chair[1:7, 1:9] = True
    on = rf.assign_segments(seg, [wall, chair], [float(wall.sum()), float(chair.sum())])
    assert on == {0: 1, 1: 0}
    # 0.5 exactly is "at least half"; one pixel fewer is not
    seg[2, 14] = 0
    assert 1 not in rf.assign_segments(seg, [wall, chair], [float(wall.sum()), float(chair.sum())])


def test_an_object_takes_its_largest_segments_label_and_counts_the_rest_as_extra_pieces():
    seg = np.zeros((10, 30), dtype=np.uint16)
    seg[0:4, 0:10] = 1  # 40 px: the table's top, labelled put_on
    seg[5:7, 0:5] = 2  # 10 px: a leg, unlabelled
    seg[0:4, 20:25] = 3  # the wall piece, labelled sit: a false label on other
    table = np.zeros_like(seg, dtype=bool)
    table[:, :12] = True
    wall = np.zeros_like(table)
    wall[:, 18:] = True
    chair = np.zeros_like(table)  # an uncertain chair nothing lies on
    scene = _scene((0, "put_on", None, "put_on", 0.9), (1, None, "below_threshold", "sit", 0.4),
                   (2, "sit", None, "sit", 0.9))
    objects = [{"class": "put_on", "name": "table"}, {"class": "other", "name": "wall"},
               {"class": "sit", "name": "chair", "certain": False}]
    objs, stray = rf.score_objects("f", scene, seg, objects, [table, wall, chair])
    t, w, c = objs
    assert (t.found, t.label, t.pieces, t.outcome) == (True, "put_on", 2, "right")
    assert (w.found, w.label, w.furniture) == (True, "sit", False)
    assert (c.found, c.certain) == (False, False) and stray == 0
    s = rf.summarise([rf.FrameScore("f", "real", False, objs, 0, stray)])["total"]
    # the uncertain chair counts for found only: 1 of 2 furniture found, 1 of 1 scored right
    assert s["furniture"] == 2 and s["found_pct"] == pytest.approx(50.0)
    assert s["scored"] == 1 and s["right_pct"] == pytest.approx(100.0)
    assert s["extra_pieces"] == pytest.approx(1.0)  # one found object, one piece beyond its first
    assert s["false_label_on_other_pct"] == pytest.approx(100.0)


def test_stairs_false_alarms_and_what_a_lower_threshold_could_gain():
    below = [rf.ObjectScore("a", "c1", "sit", True, True, None, 1, "below_threshold", "sit", 0.6),
             rf.ObjectScore("a", "c2", "sit", True, True, None, 1, "below_threshold", "toilet", 0.6),
             rf.ObjectScore("a", "s", "stairs_up", True, True, None, 1, "below_threshold", "stairs", 0.5),
             rf.ObjectScore("a", "t", "put_on", True, False, None, 0)]
    frames = [rf.FrameScore("a", "kinect1", True, below, 0),
              rf.FrameScore("b", "kinect1", False, [], 1), rf.FrameScore("c", "kinect1", False, [], 0)]
    summary = rf.summarise(frames)
    t = summary["total"]
    assert (t["stairs_false_alarm_frames"], t["frames_without_stairs"]) == (1, 2)
    assert (t["stairs_flights"], t["stairs_labelled_right"]) == (1, 0)
    assert t["below_threshold_best_right"] == 2  # the chair called sit and the flight called stairs
    assert summary["unlabelled_why"] == {"below_threshold": 3, "not_found": 1}


def test_a_rendered_frame_without_one_reading_is_left_out_with_a_line(capsys):
    """Room 1320039: a wardrobe's side 0.17 m ahead fills the Kinect v1's view, nearer than its
    range: no reading at all, which the pipeline refuses (InputError), so there is nothing to
    score; the benchmark's rooms leave it out and say so, and go on."""
    name, _, _, frame, _ = rf.rendered_room(3, 1_320_036)
    assert name == "furniture_1320039_kinect1" and not np.isfinite(frame.depth).any()
    names = [room[0] for room in rf.rendered_rooms(4, 1_320_036)]
    assert len(names) == 3 and name not in names
    assert f"{name}: left out, the frame has no reading" in capsys.readouterr().err


def test_grid_prints_markdown_rows_or_columns_padded_to_their_widest_cell():
    head, body = ["set", "found %"], [["real", "86"], ["rendered 910000", "98"]]
    assert rf.grid(head, body, markdown=True) == ["| set | found % |", "|---|---|", "| real | 86 |",
                                                  "| rendered 910000 | 98 |"]
    plain = rf.grid(head, body, markdown=False)
    assert plain == ["set              found %", "real             86", "rendered 910000  98"]

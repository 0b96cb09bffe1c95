"""perception.occlusion: what the image shows under a segment, column by column."""

from __future__ import annotations

import numpy as np
import pytest

from semsynth.perception.occlusion import NEARER_M, hidden_foot_share


def _scene(h: int = 20, w: int = 10):
    """A ground-frame cloud whose pixels lie at the range of their row: the rows below lie
    nearer, as the floor does under a camera looking down (range = 4 m - 0.1 m a row)."""
    points = np.zeros((h, w, 3), dtype=np.float32)
    points[..., 2] = (4.0 - 0.1 * np.arange(h, dtype=np.float32))[:, None]
    labels = np.full((h, w), -1, dtype=np.int32)
    floor = np.zeros((h, w), dtype=bool)
    return points, labels, floor


def test_a_nearer_segment_under_every_column_hides_the_whole_foot():
    points, labels, floor = _scene()
    labels[2:8] = 0  # the segment
    labels[8:14] = 1  # a desk in front of it
    floor[14:] = True
    assert hidden_foot_share(points, labels, floor, 0) == 1.0
    # the desk itself stands on the floor
    assert hidden_foot_share(points, labels, floor, 1) == 0.0


def test_the_floor_under_it_shows_its_foot():
    points, labels, floor = _scene()
    labels[2:8] = 0
    floor[8:] = True
    assert hidden_foot_share(points, labels, floor, 0) == 0.0


def test_the_share_counts_columns_and_passes_over_clutter_and_dropouts():
    points, labels, floor = _scene()
    labels[2:8, :] = 0
    labels[10:14, :4] = 1  # a chair under 4 of its 10 columns, below an unlabelled gap
    points[8, :, :] = np.nan  # a row of dropouts between them
    floor[14:] = True
    floor[8:10, 4:] = True  # the floor under the other 6
    assert hidden_foot_share(points, labels, floor, 0) == pytest.approx(0.4)


def test_what_lies_farther_or_at_the_same_range_hides_nothing():
    points, labels, floor = _scene()
    labels[2:8] = 0
    labels[8:12] = 1
    floor[12:] = True
    # the piece below at the segment's own range (within NEARER_M): its own ragged edge
    points[8:12, :, 2] = points[7, 0, 2] - NEARER_M / 2
    assert hidden_foot_share(points, labels, floor, 0) == 0.0
    points[8:12, :, 2] = points[7, 0, 2] + 1.0  # farther: seen through a gap, not in front
    assert hidden_foot_share(points, labels, floor, 0) == 0.0


def test_the_image_bottom_edge_is_no_evidence_and_what_lies_above_is_not_looked_at():
    points, labels, floor = _scene()
    labels[10:] = 0  # cut by the bottom edge
    labels[4:10] = 1  # above it, and nearer: a chair's back in front of a wall's upper part
    points[4:10, :, 2] = 1.0
    assert hidden_foot_share(points, labels, floor, 0) == 0.0
    assert hidden_foot_share(points, labels, floor, 5) == 0.0  # no such segment

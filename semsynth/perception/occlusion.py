"""What hides a segment's foot: the first thing the image shows below it, column by column.

A flight standing behind a desk, a chair or a night stand shows its upper treads only: its
first steps, the evidence the pipeline asks of a stairs answer (perception.stairs), lie
behind the furniture in front of it. Whether a foot is unseen because something nearer
covers it, or because there is none (a wall, a whiteboard, a cupboard front standing on
the floor), the image says directly: under each column of the segment the first pixel
that belongs to anything is either the floor (the foot is in view, and it is what it is)
or a nearer segment (the foot is hidden).
"""

from __future__ import annotations

import numpy as np

# A pixel below the segment hides its foot when it lies nearer the camera (in top view) than
# the segment's lowest pixel in that column by more than this: Kinect v1 noise at 4 m is
# 23 mm (one sigma), so 50 mm keeps a segment's own ragged bottom edge and the floor just
# in front of it from counting.
NEARER_M = 0.05


def hidden_foot_share(points: np.ndarray, labels: np.ndarray, floor: np.ndarray, seg_id: int,
                      nearer_m: float = NEARER_M) -> float:
    """Share of the segment's image columns whose first pixel below it is a nearer segment.

    ``points``: the ground-frame cloud (H, W, 3); ``labels``: the segment image (-1 none);
    ``floor``: the ground's pixels (H, W). In each column the segment's lowest pixel is
    found; going down from it, the first pixel that is another segment's or the floor's
    decides (unlabelled clutter and dropouts are passed over). A column with nothing below
    (the image's bottom edge) counts as not hidden: what the frame does not show is no
    evidence either way.
    """
    on = labels == seg_id
    cols = np.flatnonzero(on.any(axis=0))
    if cols.size == 0:
        return 0.0
    r0 = int(np.flatnonzero(on.any(axis=1))[0])
    box = np.s_[r0:, int(cols[0]) : int(cols[-1]) + 1]
    seg, lab, pts = on[box], labels[box], points[box]
    h, w = seg.shape
    has = seg.any(axis=0)
    lowest = h - 1 - np.argmax(seg[::-1], axis=0)  # the segment's lowest row in each column
    dist = np.hypot(pts[..., 0], pts[..., 2])
    other = (lab >= 0) & ~seg & np.isfinite(dist)
    decides = (other | (floor[box] & (lab < 0))) & (np.arange(h)[:, None] > lowest[None, :])
    first = np.argmax(decides, axis=0)
    idx = np.arange(w)
    hidden = (decides[first, idx] & other[first, idx]
              & (dist[first, idx] < dist[lowest, idx] - nearer_m) & has)
    return float(hidden.sum() / has.sum())

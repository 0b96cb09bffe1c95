"""Legibility metrics of a study: the numbers a tactile-graphics paper reports.

Answer metrics (accuracy, confusion matrix, information transfer) come from the answers alone;
exploration metrics (time to first contact with the target, path length, coverage, revisits) from
the finger's path over the pins, with "under the finger" meaning within the finger model's patch
radius of the finger centre, the same rule the finger model uses to build its percept.

All trajectory functions take whole arrays of one trial and are vectorised with numpy: replaying
millions of samples must not loop in Python (benchmarks/replay.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NO_ANSWER = "(none)"  # column of the confusion matrix for trials that ended without an answer


def confusion_matrix(true: list[str], pred: list[str | None], classes: list[str]) -> tuple[np.ndarray, list[str]]:
    """Counts (len(classes), len(classes) + 1): rows the presented class, columns the answer.

    The last column counts trials without an answer (time-outs) and answers outside ``classes``.
    """
    cols = list(classes) + [NO_ANSWER]
    idx = {c: i for i, c in enumerate(classes)}
    m = np.zeros((len(classes), len(cols)), dtype=np.int64)
    for t, p in zip(true, pred, strict=True):
        if t not in idx:
            continue
        m[idx[t], idx.get(p, len(classes)) if p is not None else len(classes)] += 1
    return m, cols


def information_transfer_bits(confusion: np.ndarray) -> float:
    """Maximum-likelihood estimate of transmitted information, in bits per trial.

    IT = sum_ij (n_ij / n) log2(n_ij n / (n_i. n_.j)), the estimate used in tactile-icon studies
    (Miller 1955; as applied to tactons e.g. by Tan et al. 1999). ``confusion`` may be
    non-square (a time-out column): a column is just another response category.
    """
    m = np.asarray(confusion, dtype=float)
    n = m.sum()
    if n <= 0:
        return 0.0
    row = m.sum(axis=1, keepdims=True)
    col = m.sum(axis=0, keepdims=True)
    nz = m > 0
    return float(np.sum(m[nz] / n * np.log2(m[nz] * n / (row @ col)[nz])))


def accuracy(correct: np.ndarray) -> float:
    c = np.asarray(correct, dtype=float)
    return float(c.mean()) if c.size else math.nan


@dataclass(frozen=True)
class PinGrid:
    """The pin centres of a device and a fast "which pins are under the finger" lookup.

    Pins sit on a regular grid (``pin_xy_mm``: x = x0 + col * pitch, y = y0 + row * pitch), so
    the pins near a point are found by arithmetic, then checked exactly against their centres.
    """

    xy: np.ndarray  # (rows, cols, 2) pin centres, mm
    active: np.ndarray  # (rows, cols) bool
    pitch_mm: float
    x0: float
    y0: float

    @staticmethod
    def from_spec(spec) -> PinGrid:
        xy = np.asarray(spec.pin_xy_mm(), dtype=np.float64)
        active = np.asarray(spec.active_mask(), dtype=bool)
        return PinGrid.from_arrays(xy, active, float(spec.pitch_mm))

    @staticmethod
    def from_arrays(xy: np.ndarray, active: np.ndarray, pitch_mm: float) -> PinGrid:
        rows, cols = active.shape
        x0, y0 = float(xy[0, 0, 0]), float(xy[0, 0, 1])
        gx = x0 + np.arange(cols)[None, :] * pitch_mm
        gy = y0 + np.arange(rows)[:, None] * pitch_mm
        if not (np.allclose(xy[..., 0], gx, atol=1e-6) and np.allclose(xy[..., 1], gy, atol=1e-6)):
            raise ValueError("pin centres are not on a regular grid of the given pitch")
        return PinGrid(xy=xy, active=active, pitch_mm=pitch_mm, x0=x0, y0=y0)

    @property
    def shape(self) -> tuple[int, int]:
        return self.active.shape  # type: ignore[return-value]

    def under(self, x_mm: np.ndarray, y_mm: np.ndarray, radius_mm: float) -> tuple[np.ndarray, np.ndarray]:
        """(sample index, flat pin index) of every active pin within ``radius_mm`` of each sample."""
        x = np.asarray(x_mm, dtype=np.float64)
        y = np.asarray(y_mm, dtype=np.float64)
        rows, cols = self.shape
        k = int(math.ceil(radius_mm / self.pitch_mm)) + 1
        off = np.arange(-k, k + 1)
        dr, dc = np.meshgrid(off, off, indexing="ij")
        dr, dc = dr.ravel(), dc.ravel()
        r0 = np.rint((y - self.y0) / self.pitch_mm).astype(np.int64)
        c0 = np.rint((x - self.x0) / self.pitch_mm).astype(np.int64)
        r = r0[:, None] + dr[None, :]
        c = c0[:, None] + dc[None, :]
        ok = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
        rr, cc = np.where(ok, r, 0), np.where(ok, c, 0)
        px = self.x0 + cc * self.pitch_mm
        py = self.y0 + rr * self.pitch_mm
        ok &= (px - x[:, None]) ** 2 + (py - y[:, None]) ** 2 <= radius_mm**2
        ok &= self.active[rr, cc]
        si, sj = np.nonzero(ok)
        return si, rr[si, sj] * cols + cc[si, sj]


def path_length_mm(x: np.ndarray, y: np.ndarray, contact: np.ndarray) -> float:
    """Length of the path the finger traced on the surface (segments with contact at both ends)."""
    if len(x) < 2:
        return 0.0
    seg = np.hypot(np.diff(x), np.diff(y))
    both = contact[1:] & contact[:-1]
    return float(seg[both].sum())


def coverage_and_revisits(grid: PinGrid, x: np.ndarray, y: np.ndarray, contact: np.ndarray,
                          radius_mm: float) -> tuple[float, int, np.ndarray]:
    """Share of active pins that were ever under the finger, and the number of revisits.

    A revisit is the finger entering, in contact, a cell of a grid whose cells are one patch
    diameter wide that it had already been in and left: the count of "going back" that
    exploration-strategy studies report (coverage grows, revisits cost time).
    Returns (coverage, revisits, touched) with ``touched`` the (rows, cols) bool map.
    """
    rows, cols = grid.shape
    touched = np.zeros(rows * cols, dtype=bool)
    xs, ys = x[contact], y[contact]
    if len(xs):
        _, pins = grid.under(xs, ys, radius_mm)
        touched[pins] = True
    touched = touched.reshape(rows, cols)
    n_active = int(grid.active.sum())
    cov = float(touched.sum() / n_active) if n_active else 0.0
    return cov, revisit_count(x, y, contact, 2.0 * radius_mm), touched


def revisit_count(x: np.ndarray, y: np.ndarray, contact: np.ndarray, cell_mm: float) -> int:
    if not np.any(contact):
        return 0
    cx = np.floor(x[contact] / cell_mm).astype(np.int64)
    cy = np.floor(y[contact] / cell_mm).astype(np.int64)
    cell = cx * 1_000_003 + cy
    # a new "visit" starts where the cell changes or contact was broken in between
    idx = np.flatnonzero(contact)
    brk = np.ones(len(cell), dtype=bool)
    brk[1:] = (cell[1:] != cell[:-1]) | (np.diff(idx) > 1)
    visits = cell[brk]
    _, first = np.unique(visits, return_index=True)
    return int(len(visits) - len(first))


def first_contact_time(grid: PinGrid, t: np.ndarray, x: np.ndarray, y: np.ndarray, contact: np.ndarray,
                       target_pins: np.ndarray, radius_mm: float) -> float | None:
    """Time of the first sample in contact with a target pin under the patch, or None."""
    if len(target_pins) == 0 or not np.any(contact):
        return None
    tp = np.asarray(target_pins, dtype=np.int64).reshape(-1, 2)
    pxy = grid.xy[tp[:, 0], tp[:, 1]]  # (L, 2)
    d2 = (x[:, None] - pxy[None, :, 0]) ** 2 + (y[:, None] - pxy[None, :, 1]) ** 2
    hit = contact & np.any(d2 <= radius_mm**2, axis=1)
    i = np.flatnonzero(hit)
    return float(t[i[0]]) if len(i) else None


def bootstrap_mean_ci(values: np.ndarray, n_boot: int = 2000, alpha: float = 0.05, seed: int = 0,
                      clusters: np.ndarray | None = None) -> tuple[float, float, float]:
    """Mean with a percentile bootstrap CI; with ``clusters``, whole clusters are resampled.

    Resampling participants rather than trials respects that one participant's trials are not
    independent (a slow reader is slow under every label set).
    """
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    if clusters is None or len(np.unique(clusters)) < 2:
        idx = rng.integers(0, len(v), size=(n_boot, len(v)))
        boots = v[idx].mean(axis=1)
    else:
        labels, inv = np.unique(np.asarray(clusters), return_inverse=True)
        sums = np.bincount(inv, weights=v, minlength=len(labels))
        counts = np.bincount(inv, minlength=len(labels)).astype(float)
        pick = rng.integers(0, len(labels), size=(n_boot, len(labels)))
        boots = sums[pick].sum(axis=1) / counts[pick].sum(axis=1)
    lo, hi = np.quantile(boots, [alpha / 2, 1 - alpha / 2])
    return float(v.mean()), float(lo), float(hi)

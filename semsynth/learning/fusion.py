"""A second stage on top of PointNet: its probabilities fused with the segment's own geometry.

PointNet sees a cloud normalised to the unit sphere (plus four size numbers); it does not
see where the cloud stands: a segment whose top is 0.45 m above the floor and whose lowest
point touches it is a seat or a low table, one that starts 0.8 m up and ends at the image's
top is a cupboard front or a wall, a person is 1.6 m tall and 0.4 m wide. On the segments
the pipeline really produces (issue #11: rendered rooms with walls, doors, people, boxes,
curtains and clutter, every sensor model) the network's best class is often right at
p = 0.3-0.8, under the drawing threshold, and it has no way to say "no furniture".

:class:`FusionHead` is a small late-fusion model (a multinomial logistic regression or an
ensemble of one-hidden-layer perceptrons, fitted with scikit-learn by ``benchmarks/fusion_head.py`` and
stored as plain numbers in JSON beside the weights; no pickle at load time) over

* the log of the network's output probabilities (its fine classes), and
* :func:`geometry_features` of the segment: heights above the floor, footprint, point
  count, range from the camera and the height profile,

that answers every semantic class *and* ``other`` (structure and clutter), with a
temperature and a threshold chosen on held-out validation rooms (what it promises is in
the file and in docs/MODEL_CARD.md). Applied in numpy on the network's first resample of
each cloud (the points the size features are measured on), it costs a few microseconds a
segment.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from semsynth.classes import OUTPUT_SEMANTIC
from semsynth.errors import InputError

__all__ = ["FORMAT", "FEATURE_NAMES", "HEIGHT_BINS_M", "FusionHead", "geometry_features", "head_inputs", "load"]

FORMAT = "semsynth-fusion-1"
# Edges of the height-profile bins (metres above the floor): seat height 0.40-0.50 m, table
# and desk tops 0.70-0.76 m, counters 0.90 m (Neufert), door handles ~1.0 m, people and
# doors above 1.4 m; the profile says where a segment's surfaces are.
HEIGHT_BINS_M = (0.15, 0.35, 0.55, 0.8, 1.05, 1.4, 1.9)
TOP_BAND_M = 0.05  # points this close to the segment's top count as its top surface (2 x Kinect noise at 2 m)
PROB_FLOOR = 1e-4  # network probabilities are clipped here before the log (softmax underflow)
FEATURE_NAMES = (
    "top_m", "bottom_m", "median_z_m", "z_q10_m", "z_q90_m", "z_std_m",
    "log_major_m", "log_minor_m", "log_area_m2", "log_height_over_major",
    "range_m", "log_points", "log_points_range2", "top_fraction",
    *(f"z_frac_{i}" for i in range(len(HEIGHT_BINS_M) + 1)),
)
_Q = (5.0, 95.0)  # footprint extents: 5th-95th percentile spread (a flying pixel does not stretch it)


def geometry_features(sub: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(B, n, 3) resampled clouds in metres, +z up, z = height above the floor, the camera
    above x = y = 0 (the pipeline's ground frame through :func:`ground_to_zup`), and (B,) the
    clouds' full point counts -> (B, len(FEATURE_NAMES)) float64 features.

    Heights are absolute (the floor is z = 0), the footprint is measured along the
    principal axes of the horizontal coordinates (independent of yaw), the range is the
    median horizontal distance from the camera; ``log_points_range2`` (log N + 2 log range)
    grows with the surface the sensor sees, whatever the distance."""
    sub = np.asarray(sub, np.float64)
    if sub.ndim != 3 or sub.shape[2] != 3 or sub.shape[1] < 2:
        raise InputError(f"geometry features need (B, n >= 2, 3) clouds, got shape {sub.shape}")
    counts = np.asarray(counts, np.float64)
    if counts.shape != (len(sub),) or not (counts >= 1).all():
        raise InputError("geometry features need one point count >= 1 per cloud")
    b, n = sub.shape[:2]
    pts = np.ascontiguousarray(sub.transpose(0, 2, 1))  # (B, 3, n): contiguous rows are ~3 x faster here
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    rows = np.empty((b, 4, n))  # z, along the footprint's major axis, across it, range
    rows[:, 0] = z
    np.hypot(x, y, out=rows[:, 3])
    x = x - x.mean(1, keepdims=True)
    y = y - y.mean(1, keepdims=True)
    cxx, cyy, cxy = np.einsum("ij,ij->i", x, x), np.einsum("ij,ij->i", y, y), np.einsum("ij,ij->i", x, y)
    theta = 0.5 * np.arctan2(2 * cxy, cxx - cyy)  # major axis of the footprint (closed-form 2 x 2 PCA)
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    rows[:, 1] = x * c + y * s
    rows[:, 2] = y * c - x * s
    # one sort gives every quantile (nearest rank): np.percentile costs ~10 x more here
    srt = np.sort(rows, axis=2)

    def q(row: int, pct: float) -> np.ndarray:
        return srt[:, row, min(n - 1, int(round(pct / 100.0 * (n - 1))))]

    top, bottom = srt[:, 0, -1], srt[:, 0, 0]
    zq = (q(0, 10.0), q(0, 50.0), q(0, 90.0))
    major = np.maximum(q(1, _Q[1]) - q(1, _Q[0]), 0.01)  # 1 cm floor: a log of a flat wall's thickness
    minor = np.maximum(q(2, _Q[1]) - q(2, _Q[0]), 0.01)
    rng = q(3, 50.0)
    log_n = np.log(counts)
    height = np.maximum(zq[2] - zq[0], 0.01)
    below = (z[:, None, :] < np.asarray(HEIGHT_BINS_M)[None, :, None]).mean(2)  # (B, edges): share under each
    frac = np.diff(np.concatenate([np.zeros((b, 1)), below, np.ones((b, 1))], axis=1), axis=1)
    return np.column_stack([
        top, bottom, zq[1], zq[0], zq[2], z.std(1),
        np.log(major), np.log(minor), np.log(major * minor), np.log(height / major),
        rng, log_n, log_n + 2 * np.log(np.maximum(rng, 0.3)), (z >= top[:, None] - TOP_BAND_M).mean(1),
        frac,
    ])


def head_inputs(net_probs: np.ndarray, sub: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The head's input rows: log network probabilities (clipped at PROB_FLOOR) then the
    geometry features; what :class:`FusionHead` is fitted on and applied to."""
    p = np.log(np.clip(np.asarray(net_probs, np.float64), PROB_FLOOR, 1.0))
    return np.concatenate([p, geometry_features(sub, counts)], axis=1)


@dataclass
class FusionHead:
    """A fitted second stage: standardise the inputs, each member's dense layers with ReLU
    between them, the members' mean logits / temperature, softmax over
    :data:`OUTPUT_SEMANTIC` (the last is ``other``).

    ``members``: one list of layers [(W (n_in, n_out), b (n_out,)), ...] per member of the
    ensemble (perceptrons fitted from different random starts: one start's luck moved the
    validation right-rate by 5 points); a single one-layer member is a multinomial logistic
    regression. ``network_classes``: the network outputs it was fitted on (in order).
    ``threshold``: the probability chosen on validation for drawing a label (see
    ``meta["promise"]``)."""

    network_classes: tuple[str, ...]
    mean: np.ndarray
    scale: np.ndarray
    members: list[list[tuple[np.ndarray, np.ndarray]]]
    temperature: float = 1.0
    threshold: float | None = None
    outputs: tuple[str, ...] = tuple(str(c) for c in OUTPUT_SEMANTIC)
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n_in = len(self.network_classes) + len(FEATURE_NAMES)
        self.mean = np.asarray(self.mean, np.float64)
        self.scale = np.asarray(self.scale, np.float64)
        self.members = [[(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in layers]
                        for layers in self.members]
        if self.mean.shape != (n_in,) or self.scale.shape != (n_in,) or not (self.scale > 0).all():
            raise InputError(f"fusion head: mean and scale must be {n_in} numbers (scale > 0)")
        if tuple(self.outputs) != tuple(str(c) for c in OUTPUT_SEMANTIC):
            raise InputError(f"fusion head: outputs must be {[str(c) for c in OUTPUT_SEMANTIC]}")
        if not self.members or not all(self.members):
            raise InputError("fusion head: no members, or a member without layers")
        for j, layers in enumerate(self.members):
            width = n_in
            for k, (w, b) in enumerate(layers):
                if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
                    raise InputError(f"fusion head: member {j} layer {k} has shape {w.shape} / {b.shape}, "
                                     f"expected ({width}, m) / (m,)")
                width = w.shape[1]
            if width != len(self.outputs):
                raise InputError(f"fusion head: member {j} gives {width} outputs, not {len(self.outputs)}")
        finite = [self.mean, self.scale, *(a for layers in self.members for wb in layers for a in wb)]
        if not all(np.isfinite(a).all() for a in finite):
            raise InputError("fusion head: numbers must be finite")
        if not self.temperature > 0:
            raise InputError(f"fusion head: temperature must be > 0, got {self.temperature}")
        if self.threshold is not None and not 0.0 <= float(self.threshold) <= 1.0:
            raise InputError(f"fusion head: threshold must be in [0, 1], got {self.threshold}")

    def check_network(self, classes) -> None:
        """Refuse a network whose outputs are not the ones this head was fitted on."""
        if tuple(str(c) for c in classes) != tuple(self.network_classes):
            raise InputError(f"fusion head was fitted on network classes {list(self.network_classes)}, "
                             f"not {[str(c) for c in classes]}")

    def logits(self, x: np.ndarray) -> np.ndarray:
        """(B, n_in) head inputs -> (B, n_outputs) logits (before the temperature)."""
        z = (np.asarray(x, np.float64) - self.mean) / self.scale
        out = 0.0
        for layers in self.members:
            h = z
            for k, (w, b) in enumerate(layers):
                h = h @ w + b
                if k < len(layers) - 1:
                    h = np.maximum(h, 0.0)
            out = out + h
        return out / len(self.members)

    def proba_from_inputs(self, x: np.ndarray) -> np.ndarray:
        z = self.logits(x) / self.temperature
        z -= z.max(1, keepdims=True)
        e = np.exp(z)
        return e / e.sum(1, keepdims=True)

    def predict_proba(self, net_probs: np.ndarray, sub: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """(B, n_outputs) probabilities of every semantic class and ``other``, rows sum to 1."""
        return self.proba_from_inputs(head_inputs(net_probs, sub, counts))

    def to_dict(self) -> dict:
        return {"format": FORMAT, "network_classes": list(self.network_classes), "outputs": list(self.outputs),
                "features": [*(f"log_p_{c}" for c in self.network_classes), *FEATURE_NAMES],
                "mean": self.mean.tolist(), "scale": self.scale.tolist(),
                "members": [[{"W": w.tolist(), "b": b.tolist()} for w, b in layers] for layers in self.members],
                "temperature": float(self.temperature), "threshold": self.threshold, "meta": self.meta}

    def save(self, path: str | Path) -> Path:
        from semsynth.io import fileio

        return fileio.write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")


def load(path: str | Path) -> FusionHead:
    """A head written by :meth:`FusionHead.save`; anything else is an InputError naming the file."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError("fusion head file not found", path) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not a fusion head file ({type(exc).__name__}: {exc})", path) from None
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise InputError(f"not a fusion head file (format must be {FORMAT!r})", path)
    feats = d.get("features")
    if feats is not None and list(feats[len(d.get("network_classes", [])):]) != list(FEATURE_NAMES):
        raise InputError("fusion head was fitted on other geometry features than this version computes", path)
    try:
        return FusionHead(network_classes=tuple(d["network_classes"]), mean=d["mean"], scale=d["scale"],
                          members=[[(lay["W"], lay["b"]) for lay in layers] for layers in d["members"]],
                          temperature=float(d.get("temperature", 1.0)), threshold=d.get("threshold"),
                          outputs=tuple(d.get("outputs", ())), meta=dict(d.get("meta") or {}))
    except InputError as exc:
        raise InputError(exc.reason, path) from None
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"malformed fusion head ({type(exc).__name__}: {exc})", path) from None

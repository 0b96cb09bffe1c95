"""Segment classification with the shipped PointNet weights.

``load_default()`` reads ``semsynth/learning/weights/pointnet_semsynth.pt`` (trained on the
procedural furniture of :mod:`semsynth.learning.shapes`, see docs/MODEL_CARD.md) and returns a
:class:`Classifier`. ``predict(points)`` takes one (N, 3) cloud in metres with +z up
(gravity), any yaw and position, 50 <= N <= 200,000 points, and returns a
:class:`Prediction`: the semantic label (sit, put_on, put_in, bathtub, toilet, stairs),
the fine ModelNet40-style label and the semantic probability (the softmax mass of the
fine classes that make up the semantic class). The pipeline's ground-frame segments
(y up) are converted with :func:`ground_to_zup` or ``frame="ground"``.

Inference runs the batch-norm-folded network (:func:`semsynth.learning.pointnet.fold_batchnorm`)
on fixed-seed resamples of each cloud, so the same input always gets the same answer.
With ``views > 1`` every cloud is also seen turned about the vertical by 360 / views
degrees, each time with a fresh resample, and the probabilities are averaged (test-time
augmentation; the default is the largest count that keeps a batch of 8 within the 2 ms
per segment budget on one thread, measured by benchmarks/classify.py).

Weights trained with size features (``n_size`` in the model config) also read how big the
cloud is, from the first resample, in metres (:func:`semsynth.learning.pointnet.size_features`);
a cloud whose extents are no furniture's in metres (millimetres, say, or a unit-sphere
CAD model) is classified by shape alone.

Weights trained with the explicit ``other`` output (structure and clutter: walls, doors,
people, boxes; issue #11) answer :data:`~semsynth.classes.OTHER` for those, and weights
that carry a calibration (``meta["calibration"]``: a temperature fitted on held-out
validation segments, :mod:`semsynth.learning.calibrate`) divide their logits by it, so that
``prob`` means what it says; ``threshold`` is then the probability the calibration chose
for drawing a label (None for older weights: the pipeline keeps the paper's 0.85).
"""

from __future__ import annotations

import json
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from semsynth.classes import (
    FINE_CLASSES,
    NETWORK_CLASSES,
    OTHER,
    OUTPUT_FINE,
    OUTPUT_SEMANTIC,
    SEMANTIC_OF,
    FineClass,
    SemanticClass,
)
from semsynth.errors import InputError
from semsynth.learning.fusion import FusionHead
from semsynth.learning.pointnet import FoldedForward, PointNet, fold_batchnorm, resample, size_features
from semsynth.learning.shapes.views import ground_to_zup

WEIGHTS_DIR = Path(__file__).parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "pointnet_semsynth.pt"
MIN_POINTS = 50  # issue #3: fewer points than this say nothing about a shape
MAX_POINTS = 200_000  # issue #3: a whole 640 x 480 frame's worth of one segment, roughly
DEFAULT_VIEWS = 2  # test-time views; measured here: see docs/MODEL_CARD.md
FUSION_SUFFIX = ".fusion.json"  # the fusion head beside the weights (semsynth.learning.fusion)
# load_default leaves the shipped fusion head off: on main's pipeline (cbdf067) it labelled
# 62 % of the objects of benchmarks/real_frames.py's held-out rooms 910000 right against the
# network's 65 % (930000: 55 against 52 %; real frames 30 against 33 %), wrong unchanged and
# furniture labels on `other` objects 4 -> 0 %: not better on both sets, so an option
# (load_default(fusion=True), Pipeline(classifier="fusion")); docs/MODEL_CARD.md, "Fusion head".
DEFAULT_FUSION: bool = False

__all__ = ["Classifier", "Prediction", "load_default", "load", "ground_to_zup", "check_points"]


@dataclass(frozen=True)
class Prediction:
    """What the network says about one cloud (the classify stage's output, one per segment)."""

    label: SemanticClass  # one of NETWORK_CLASSES or OTHER (stairs is not yet up or down)
    fine_label: FineClass | None  # fine class (None for a semantic-only model, and for OTHER)
    prob: float  # probability of ``label``
    fine_prob: float | None
    probs: dict[SemanticClass, float]  # every semantic class's probability

    def to_dict(self) -> dict:
        return dict(label=self.label, fine_label=self.fine_label, prob=self.prob, fine_prob=self.fine_prob,
                    probs=self.probs)


def check_points(points, source: str | None = None) -> np.ndarray:
    """Validate one cloud: (N, 3) finite numbers, MIN_POINTS <= N <= MAX_POINTS; float32.

    Kept cheap (one pass for the finiteness test): it runs on every segment of every frame."""
    try:
        arr = np.asarray(points, dtype=np.float32)
    except (TypeError, ValueError):
        raise InputError("points must be an (N, 3) array of numbers", source) from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array, got shape {arr.shape}", source)
    if len(arr) < MIN_POINTS:
        raise InputError(f"need at least {MIN_POINTS} points to classify, got {len(arr)}", source)
    if len(arr) > MAX_POINTS:
        raise InputError(f"at most {MAX_POINTS} points per segment, got {len(arr)}", source)
    if not np.isfinite(arr.sum(dtype=np.float64)):  # NaN and inf propagate through the sum
        raise InputError("points contain NaN or inf", source)
    return arr


class Classifier:
    """A trained PointNet (BN folded) plus its class lists and point count."""

    def __init__(self, model: PointNet, classes: Sequence[str], points: int, meta: dict | None = None,
                 views: int = DEFAULT_VIEWS, fusion: FusionHead | None = None):
        if int(views) < 1:
            raise InputError(f"views must be >= 1, got {views}")
        self.views = int(views)
        self.model = fold_batchnorm(model)
        self._infer = FoldedForward(self.model)  # the folded network's logits, at less set-up a call
        self.classes = tuple(classes)
        self.points = int(points)
        self.meta = meta or {}
        known = {FINE_CLASSES: True, OUTPUT_FINE: True, NETWORK_CLASSES: False, OUTPUT_SEMANTIC: False}
        if self.classes not in known:
            raise InputError(f"weights have unknown classes {self.classes}")
        self.fine = known[self.classes]
        cal = self.meta.get("calibration") or {}
        # logits / temperature: fitted on held-out validation segments (1.0: uncalibrated)
        self.temperature = float(cal.get("temperature", 1.0))
        if not self.temperature > 0:
            raise InputError(f"calibration temperature must be > 0, got {self.temperature}")
        self.threshold: float | None = cal.get("threshold")
        # view v turned about the vertical by 360 v / views degrees
        self._turns = []
        for v in range(self.views):
            a = 2 * np.pi * v / self.views
            c, s = np.cos(a), np.sin(a)
            self._turns.append(np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]], np.float32))
        # view v resamples with np.random.default_rng(v), restarted for every cloud; the
        # seeded state is kept and restored (~6 us) instead of seeding anew (~35 us, 18
        # times a frame on the real Kinect frame), one generator per thread (a classifier
        # is shared between pipelines: Pipeline's _default_classifier)
        self._seeded = [np.random.default_rng(v).bit_generator.state for v in range(self.views)]
        self._local = threading.local()
        self.fusion: FusionHead | None = None
        self.set_fusion(fusion)  # also sets has_other, semantic_classes and the output maps

    def set_fusion(self, head: FusionHead | None) -> None:
        """Put a second stage (:class:`semsynth.learning.fusion.FusionHead`) on top of the
        network, or take it off (None). The head reads where a segment stands (its height
        above the floor, its range from the camera), so it answers only clouds in the
        pipeline's ground frame (``frame="ground"``: floor at y = 0, camera above x = z = 0),
        with every semantic class and ``other``, and ``threshold`` becomes the one chosen for
        it on validation; other clouds get the network's own answer."""
        if head is not None:
            head.check_network(self.classes)
        self.fusion = head
        cal = self.meta.get("calibration") or {}
        net_other = str(OTHER) in self.classes
        self.threshold = cal.get("threshold") if head is None else head.threshold
        self.has_other = net_other or head is not None
        # what ground-frame predictions answer (the pipeline's), and what the network alone does
        self.semantic_classes = OUTPUT_SEMANTIC if self.has_other else NETWORK_CLASSES
        self._net_semantic = OUTPUT_SEMANTIC if net_other else NETWORK_CLASSES
        m = np.zeros((len(self.classes), len(self._net_semantic)), np.float32)
        for i, c in enumerate(self.classes):
            sem = SEMANTIC_OF[FineClass(c)] if self.fine and c != OTHER else SemanticClass(c)
            m[i, self._net_semantic.index(sem)] = 1
        self._to_semantic = m  # output -> semantic class (fine classes sum into theirs; other is other)
        # fine outputs of each semantic class (the head picks the class, the network its fine class)
        self._fine_of = {sem: np.array([self.fine and c != OTHER and SEMANTIC_OF[FineClass(c)] == sem
                                        for c in self.classes[: len(FINE_CLASSES)]])
                         for sem in OUTPUT_SEMANTIC}

    def _prepare(self, points, frame: str, source: str | None, normalise: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(views, points, 3) normalised network inputs of one cloud, and its first
        resample in metres (what the size features are measured on). ``normalise=False``
        leaves the views in metres, for :func:`normalize_views` over a whole batch."""
        arr = self._checked(points, frame, source)
        out, first = self._views(arr, frame, range(self.views))
        return (normalize_views(out) if normalise else out), first

    def _checked(self, points, frame: str, source: str | None) -> np.ndarray:
        """One cloud as float32 (N, 3), checked (:func:`check_points`, the frame, not one point)."""
        arr = check_points(points, source)
        if frame not in ("zup", "ground"):
            raise InputError(f"frame must be 'zup' or 'ground', got {frame!r}")
        # (one point repeated: no point differs from the first; a frame change keeps that)
        probe = arr[:: max(1, len(arr) // 1000)]
        if not (probe != probe[0]).any() and not (arr != arr[0]).any():
            raise InputError("all points are the same point", source)
        return arr

    def _views(self, arr: np.ndarray, frame: str, views: Sequence[int]) -> tuple[np.ndarray, np.ndarray | None]:
        """The views ``views`` of one checked cloud in metres, (len(views), points, 3), and
        view 0's resample before its turn (None when view 0 is not among them). Each view
        draws from its own seeded generator, so a view is the same whichever others are taken."""
        n = self.points
        out = np.empty((len(views), n, 3), np.float32)
        first = None
        for k, v in enumerate(views):
            # fixed seed: the same cloud always gets the same answer. The resample draws
            # indices only, so it is taken first and only its n points change frame (the
            # same points as turning the whole cloud first, at a fraction of the copy)
            sub = resample(arr, n, self._view_rng(v))
            if frame == "ground":
                sub = ground_to_zup(sub)
            if v == 0:
                first = sub
            np.matmul(sub, self._turns[v], out=out[k])
        return out, first

    def _view_rng(self, v: int) -> np.random.Generator:
        """This thread's generator for view ``v``, in the state np.random.default_rng(v)
        starts in: the same draws as a fresh default_rng(v)."""
        rngs = getattr(self._local, "rngs", None)
        if rngs is None:
            rngs = self._local.rngs = [np.random.default_rng(v) for v in range(self.views)]
        rng = rngs[v]
        rng.bit_generator.state = self._seeded[v]
        return rng

    def size_features(self, clouds: Sequence, frame: str = "zup") -> np.ndarray:
        """(len(clouds), 4) size features the network is given for each cloud: log height,
        log footprint extents (metres) and a known flag; all zeros where the cloud is no
        furniture's size in metres (see :func:`semsynth.learning.pointnet.size_features`)."""
        subs = [self._prepare(c, frame, f"cloud {i}")[1] for i, c in enumerate(clouds)]
        return size_features(np.stack(subs)).numpy() if subs else np.zeros((0, 4), np.float32)

    def predict(self, points, frame: str = "zup") -> Prediction:
        """Classify one (N, 3) cloud (metres, +z up unless ``frame="ground"``)."""
        return self.predict_batch([points], frame=frame)[0]

    def predict_batch(self, clouds: Sequence, frame: str = "zup", sure_at: float | None = None) -> list[Prediction]:
        """Classify several clouds in one forward pass (each resampled to ``self.points``).

        ``sure_at``: the probability the caller will take a label at (the pipeline's
        threshold). Where it is given, a cloud's later views are skipped when its first
        leaves every class so far under it that no mean over all the views could reach it
        (see :meth:`network_outputs`): its ``prob`` and ``label`` are then the first view's,
        still under ``sure_at``. None: every view of every cloud, as before."""
        if isinstance(clouds, np.ndarray) and clouds.ndim == 2:
            raise InputError("predict_batch takes a list of (N, 3) clouds; use predict for one cloud")
        if len(clouds) == 0:
            return []
        prob, first, counts = self.network_outputs(clouds, frame, sure_at=sure_at)
        fused = self.fusion is not None and frame == "ground"
        if fused:  # the second stage: network probabilities + the segment's geometry
            sems, names = self.fusion.predict_proba(prob, first, counts), OUTPUT_SEMANTIC
        else:
            sems, names = prob @ self._to_semantic, self._net_semantic
        out = []
        for p, sem in zip(prob, sems, strict=True):
            si = int(sem.argmax())
            label = names[si]
            fine_label = fine_prob = None
            if self.fine and label != OTHER:
                fi = int(p[: len(FINE_CLASSES)].argmax())  # the best furniture class (other is last)
                if fused:  # the head chose the semantic class: the network's best fine class in it
                    fi = int(np.argmax(np.where(self._fine_of[label], p[: len(FINE_CLASSES)], -1.0)))
                fine_label, fine_prob = FineClass(self.classes[fi]), float(p[fi])
            out.append(Prediction(label, fine_label, float(sem[si]), fine_prob,
                                  {c: float(v) for c, v in zip(names, sem, strict=True)}))
        return out

    def network_outputs(self, clouds: Sequence, frame: str = "zup", sure_at: float | None = None,
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The network's own view of several clouds: (M, n_out) output probabilities
        (temperature applied, averaged over the views), (M, points, 3) each cloud's first
        resample in metres, +z up (what the size and fusion features are measured on), and
        (M,) each cloud's point count.

        ``sure_at`` (see :meth:`skips_views`): the first view of every cloud goes first, and
        the others only for the clouds whose first view gives some semantic class at least
        ``views * sure_at - (views - 1)``: below that even views at probability 1 leave the
        mean under ``sure_at``, so no class of theirs can be sure. Those clouds keep their
        first view's probabilities. On the real Kinect frame 6 of its 9 clouds, and 61 of
        the 102 clouds of the 8 real frames and benchmarks/pipeline.py's 20 rendered frames
        (views 2, threshold 0.85: first view under 0.70; none of them reached 0.85 on two).
        The network runs twice then (9 clouds, then 3: 4.25 against 4.79 ms for the 18 in
        one pass, measured here, thread time: each pass costs ~0.5 ms besides its clouds)."""
        if sure_at is not None and self.skips_views:
            return self._outputs_lazy(clouds, frame, float(sure_at))
        prepared = [self._prepare(c, frame, f"cloud {i}", normalise=False) for i, c in enumerate(clouds)]
        counts = np.array([len(c) for c in clouds], np.int64)
        x = normalize_views(np.concatenate([p for p, _ in prepared]))
        first = np.stack([s for _, s in prepared])
        size = None
        if self.model.n_size:  # one batched call: measured 3x cheaper than one per cloud
            size = size_features(first).repeat_interleave(self.views, dim=0)
        # one pass for the whole batch. Passes of 2 clouds made the network 0.9 ms faster on
        # the real Kinect frame but the pipeline no faster: its other stages lost as much
        # (measured here with benchmarks/pipeline.py --only-real: transform +0.5-1 ms,
        # ground +1 ms; the allocator keeps less memory mapped between frames, assumed)
        prob = self._forward(x, size)
        return prob.reshape(len(clouds), self.views, -1).mean(axis=1), first, counts

    @property
    def skips_views(self) -> bool:
        """Whether ``sure_at`` can skip views: several views, no fusion head (it reads every
        probability) and no ``other`` output (the pipeline's label_reason tells ``other``
        from ``below_threshold`` by the best class, which a skipped view could change)."""
        return self.views > 1 and self.fusion is None and str(OTHER) not in self.classes

    def _forward(self, x: np.ndarray, size: torch.Tensor | None) -> np.ndarray:
        """Output probabilities (temperature applied) of normalised network inputs."""
        with torch.inference_mode():
            logits = self._infer(torch.from_numpy(x), size)
            return torch.softmax(logits / self.temperature, dim=1).numpy()

    def _outputs_lazy(self, clouds: Sequence, frame: str, sure_at: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`network_outputs` with ``sure_at``: the first views, then the rest where
        they could matter. The views are drawn as in one pass (each from its own seeded
        generator) and averaged by the same mean; only the GEMMs' batches differ."""
        arrs = [self._checked(c, frame, f"cloud {i}") for i, c in enumerate(clouds)]
        counts = np.array([len(a) for a in arrs], np.int64)
        firsts = [self._views(a, frame, (0,)) for a in arrs]
        first = np.stack([s for _, s in firsts])
        # the size features' ~30 small torch calls without autograd's bookkeeping: the same
        # kernels, 0.47 -> 0.39 ms for the real Kinect frame's 9 clouds (measured here)
        with torch.inference_mode():
            size = size_features(first) if self.model.n_size else None
        p0 = self._forward(normalize_views(np.concatenate([v for v, _ in firsts])), size)
        v = self.views
        # a margin of 1e-4 for the float32 sums of the semantic classes and the mean
        bound = v * sure_at - (v - 1) - 1e-4
        more = np.flatnonzero((p0 @ self._to_semantic).max(axis=1) >= bound)
        prob = p0
        if more.size:
            rest = range(1, v)
            x = normalize_views(np.concatenate([self._views(arrs[i], frame, rest)[0] for i in more]))
            pr = self._forward(x, None if size is None else size[more].repeat_interleave(v - 1, dim=0))
            both = np.concatenate([p0[more][:, None], pr.reshape(more.size, v - 1, -1)], axis=1)
            prob = p0.copy()
            prob[more] = both.mean(axis=1)
        return prob, first, counts

def normalize_views(views: np.ndarray) -> np.ndarray:
    """:func:`semsynth.learning.pointnet.normalize` of every cloud of a (B, N, 3) float32
    batch at once: the same operations in the same order per cloud, so the same numbers
    (tests/test_classify.py checks it), at a few numpy calls for the batch instead of
    per cloud (~35 us each)."""
    p = views - views.mean(axis=1, keepdims=True)
    # each point's squared radius as numpy sums an axis of three, ((x^2 + y^2) + z^2),
    # without its slow reduction over so short an axis: the batch's normalisation 0.18 ->
    # 0.12 ms for 9 clouds of 384 points (measured here, one thread)
    sq = p[..., 0] ** 2
    sq += p[..., 1] ** 2
    sq += p[..., 2] ** 2
    r = np.sqrt(sq.max(axis=1))
    return p / np.maximum(r, np.float32(1e-6))[:, None, None]


def load(path: str | Path, views: int = DEFAULT_VIEWS, fusion: bool | str | Path | None = None) -> Classifier:
    """A classifier from a weights file written by :func:`export_weights` or a training
    checkpoint (best.pt / last.pt of ``semsynth train``).

    ``fusion``: a second stage (:mod:`semsynth.learning.fusion`) on top of the network:
    a head file, True for the one beside the weights (``NAME.fusion.json``), None or
    False for the network alone."""
    path = Path(path)
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
        meta = ck["meta"]
        model = PointNet(**meta["model"])
        model.load_state_dict({k: v.float() for k, v in ck["model"].items()})
    except FileNotFoundError:
        raise InputError("weights file not found", path) from None
    except Exception as exc:  # a torch/pickle error or missing keys: not a weights file of ours
        raise InputError(f"not a SemSynth weights file ({type(exc).__name__}: {exc})", path) from None
    points = int(meta.get("points") or meta["config"]["points"])
    head = None
    if fusion is True:
        fusion = path.with_suffix(FUSION_SUFFIX)
    if fusion not in (None, False):
        from semsynth.learning import fusion as fusion_module

        head = fusion_module.load(fusion)
    return Classifier(model, meta["classes"], points, meta, views=views, fusion=head)


def load_default(views: int = DEFAULT_VIEWS, fusion: bool | str | Path | None = DEFAULT_FUSION) -> Classifier:
    """The shipped classifier (no download, no argument); ``fusion`` as in :func:`load`."""
    return load(DEFAULT_WEIGHTS, views=views, fusion=fusion)


def export_weights(checkpoint: str | Path, out: str | Path = DEFAULT_WEIGHTS, card: dict | None = None) -> Path:
    """Write the model of a training checkpoint as a small weights file (+ model-card JSON)."""
    from semsynth.io import fileio

    ck = torch.load(checkpoint, map_location="cpu", weights_only=True)
    meta = dict(ck["meta"])
    meta["points"] = meta["config"]["points"]
    slim = {"model": ck["model"], "meta": meta}
    import io

    buf = io.BytesIO()
    torch.save(slim, buf)
    out = Path(out)
    fileio.write_bytes(out, buf.getvalue())
    if card is not None:
        fileio.write_text(out.with_suffix(".json"), json.dumps(card, indent=2) + "\n")
    return out

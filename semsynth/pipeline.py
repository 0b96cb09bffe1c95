"""One depth frame in, one tactile pin frame and its scene description out.

:class:`Pipeline` holds what is costly to set up (camera rays, the device, the label
set, the classifier) so that many frames can be processed in one process;
:func:`synthesize` is the one-call form. Stages run in the order of
docs/ARCHITECTURE.md and each one's time goes into ``scene["timing_ms"]``.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import logging
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from semsynth import __version__
from semsynth.classes import SemanticClass, resolve_stairs
from semsynth.errors import InputError
from semsynth.io.depthio import DEFAULT_DEPTH_SCALE, check_depth_scale, load_depth
from semsynth.perception.camera import Camera, Pose, resolve_camera
from semsynth.perception.features import FeatureThresholds, SegmentFeatures, compute_features
from semsynth.perception.ground import DCGDParams, GroundResult, RansacParams, detect_ground
from semsynth.perception.merge import absorb_into_flights, footprints_within, merge_pieces
from semsynth.perception.occlusion import hidden_foot_share
from semsynth.perception.segment import Segmentation, SegmentParams, segment
from semsynth.perception.stairs import (
    LEVEL_BAND_M,
    LEVEL_STEP_PX,
    MAX_FIRST_RISERS,
    RISER_M,
    Treads,
    descent_mask,
    even_flight,
    find_treads,
    find_treads_many,
    flight_footprint,
    level_cloud,
    level_mask,
)
from semsynth.perception.walls import wall_mask
from semsynth.tactile.device import DeviceSpec, load_device
from semsynth.tactile.labels import LabelSet, load_label_set
from semsynth.tactile.scene import SceneObject
from semsynth.tactile.synthesis import (
    FAR_M,
    NEAR_M,
    PinMapper,
    Placement,
    ViewField,
    blank_frame,
    device_levels,
    raw_pins,
    synthesize_pins,
)

if TYPE_CHECKING:  # the classifier (and torch) load only when a classifier is asked for
    from semsynth.learning.classify import Prediction

logger = logging.getLogger(__name__)

SCHEMA_VERSION = 1

# Paper, section "Semantic classification": only predictions with probability higher than
# 0.85 are kept; below it the object is mapped by its geometry alone. Calibrated weights
# carry their own threshold (Classifier.threshold, chosen on validation segments; see
# docs/MODEL_CARD.md), which the pipeline uses unless a prob_threshold is given.
PROB_THRESHOLD = 0.85

# A stairs segment whose points lie mostly below the floor plane by more than this goes
# down (one Kinect-noise sigma at 4 m is 23 mm; a stair riser is at least 100 mm).
DROP_BELOW_M = 0.05

# Treads alone make a segment stairs, where the network answers another class under the
# threshold, only when it gives stairs at least this probability. Measured on 2,100
# rendered rooms (benchmarks/real_frames.py's rendered_room, seeds 910000, 920000,
# 940000-980000 and 1100000-1370000, 60 each) and the 8 real frames: treads alone made
# three flights of furniture, the network unsure (a bench's seat over its panel ends,
# 1170039; a chair, 1190011; a toilet, 1230031: p(stairs) 0.011, 0.036, 0.001), and three of
# true flights (1210014, 1260056 and the real kv2_stairs_0000: 0.24, 0.33, 0.19). 0.08 is
# the geometric middle of 0.036 and 0.19; no other flight was labelled on that path. Then,
# on fresh seeds 1380000-1420000: a fourth (a night stand, 1400025, RealSense: 0.035) no
# longer drawn as stairs, nothing else changed.
TREADS_MIN_STAIRS_P = 0.08

# the labels a stair flight is drawn with
FLIGHT_LABELS = (SemanticClass.STAIRS_UP, SemanticClass.STAIRS_DOWN)

# A stairs answer with no first step seen is stairs when a nearer segment covers its foot
# in at least HIDDEN_FOOT_SHARE of its image columns (perception.occlusion) and the network
# gives stairs at least HIDDEN_FOOT_MIN_P: a flight behind a desk, a chair or a night stand
# shows its upper part only. Measured on 1,380 rendered rooms (real_frames.rendered_room,
# seeds 910000-990000, 1010000, 1100000-1170000, 1380000-1420000, 60 each) and the 8 real frames,
# over every segment the network called stairs at p >= 0.85 with no flight and no first
# step (42): the pieces of 7 flights (a flight behind a chair, 990044 and 1420044; behind a
# desk, 1170008; a night stand, 1420002; the upper parts of 4 drawn flights) were hidden
# over 0.62-1.00 of their columns, at p = 0.972-1.000; the walls and furniture at 0-0.53
# except a toilet behind a sofa (1170007: 0.99, p = 0.886), with the wall at 0.53 (1110015,
# p = 0.853) and the real kv2 living room's sofa behind its table (0.37, p = 0.883). 0.6 lies
# between 0.53 and 0.62; 0.95 between 0.886 and 0.972. Those seeds include the held-out
# 930000, 990000 and 1010000 (990044 is one of the flights). Then, on fresh seeds
# 1430000-1470000 (300 rooms): nothing changed, no flight gained and no false alarm; on
# fresh 1480000-1570000 (600 rooms, 600 pit rooms): 3 flights gained (1550050, 1560002,
# 1570050: p = 0.96-1.00, hidden over 0.98-1.00), no stairs on the 400 frames without them.
HIDDEN_FOOT_SHARE = 0.6
HIDDEN_FOOT_MIN_P = 0.95


# Frames are processed at every step-th pixel, the step that brings them nearest this many
# pixels (see Pipeline.__init__): VGA, the Kinect v1 depth resolution the stages'
# parameters were measured at. 730 x 530 (SUN RGB-D) stays whole, 1280 x 720, 1024 x 1024
# and 1440 x 1080 go at every 2nd pixel.
WORK_PIXELS = 640 * 480

# A stairwell is looked for in each patch of hole pixels at least this large: a tread seen
# at 4 m by a Kinect v1 covers ~ 200 px (0.9 m wide x 0.28 m deep, foreshortened), and a
# flight needs two (find_treads; assumed, from that footprint, not from any one frame).
MIN_STAIRWELL_PX = 400
# The level test's column step (stairs.LEVEL_STEP_PX, 2 rows) and, where it finds no flight
# in a patch, 1 row. A stairwell seen from its top shows each tread as a strip of
# tread - riser / tan(view) of run (the nose above hides the rest): from 1.7-1.8 m off its
# edge, a camera 1.0-1.2 m up sees code treads (0.25-0.32 m run, 0.15-0.19 m rise) 1-3 rows
# tall (the rendered rooms' flights, by that formula and the camera model), so the pixel
# two rows away lies on the next tread. Two rows first: over one the run is half as long
# against the same noise (the 1-row step alone lost two RealSense stairwells the 2-row
# step finds, 940010 and 940028). Measured (rendered rooms 910000, 920000, 940000-980000,
# 60 each, 133 flights; with find_treads' deepest-tread-farther test): 3 more stairwells
# (910046 and 970028, RealSense, in the second pass; 970016, Kinect v1), none lost, no
# stairs on the 280 frames without them nor on the 240 pit rooms of _add_stairwells.
STAIRWELL_STEPS_PX = (LEVEL_STEP_PX, 1)
# a stairwell's side walls stand where its treads end; the flight's segment keeps this far
# inside (its footprint loses 2 x 5 cm of a >= 0.8 m flight: IRC R311.7.1 asks 0.9 m)
STAIRWELL_WALL_M = 0.05

# Why a segment carries no label (scene.json "label_reason"):
LABEL_REASONS = (
    "no_classifier",  # geometry only was asked for
    "below_threshold",  # the network's best class is under prob_threshold
    "other",  # the network says: no furniture (structure, clutter)
    "stairs_without_treads",  # the network says stairs but no tread is seen one riser off the floor
    "wall",  # most of its pixels lie on a room wall (perception.walls) and it has no treads
)


# glibc's malloc gives freed memory back to the system when more than M_TRIM_THRESHOLD lies
# free at the top of the heap, and maps blocks above M_MMAP_THRESHOLD afresh, so a frame's
# large arrays (a VGA float32 plane is 1.2 MB, a cloud 3.7 MB) came back each frame as new
# pages: 1,900-2,800 page faults a frame on the real Kinect frame (benchmarks/pipeline.py
# --only-real), ~5.7 us each here (filling a fresh 1.2 MB array took 1.7 ms, a reused one
# 0.09 ms). With these two limits raised a frame takes 1-16 faults and runs ~8 % faster
# (81.5 / 79.9 against 87.9 / 85.8 ms median, alternating processes, this machine); the
# process keeps what it freed, up to M_TRIM_KEEP at the heap's top, for the next frame
# (peak memory unchanged: 424 MB either way). SEMSYNTH_KEEP_FREED_MEMORY=0 leaves malloc alone.
M_MMAP_KEEP = 32 * 2**20  # blocks up to this from the heap (glibc's largest allowed value)
M_TRIM_KEEP = 256 * 2**20  # freed memory kept at the heap's top before it is given back
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc malloc.h


@functools.lru_cache(maxsize=1)
def keep_freed_memory() -> bool:
    """Raise glibc's trim and mmap thresholds (see M_TRIM_KEEP), once per process; True
    when done. A no-op off Linux, or with SEMSYNTH_KEEP_FREED_MEMORY=0.

    It changes malloc for the whole process, so the library never calls it by itself: the
    ``semsynth`` command and the speed benchmarks do, and a program that runs frames in a
    loop (a study app, a robot node) may call it once at start-up."""
    if not sys.platform.startswith("linux") or os.environ.get("SEMSYNTH_KEEP_FREED_MEMORY", "1") == "0":
        return False
    mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
    if mallopt is None:
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, M_MMAP_KEEP)) and bool(mallopt(_M_TRIM_THRESHOLD, M_TRIM_KEEP))


class StageClock:
    """Milliseconds per stage, each ``lap`` timed from the previous one (what goes into
    ``timing_ms``; Pipeline.run and the stream's frames share it)."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.ms[stage] = round((now - self._t) * 1000.0, 3)
        self._t = now

    def total(self) -> None:
        self.ms["total"] = round(sum(self.ms.values()), 3)


@dataclass(frozen=True)
class SegmentLabel:
    """The classify stage's verdict on one segment.

    ``prediction``: the network's answer (None without a classifier, and on walls and
    stairwells, which are not classified: see Pipeline._classify). ``label``: what the
    pins show: the prediction's class when it is sure enough and the segment is not cut by
    the view (a stair flight whatever cuts it), stairs resolved to up or down; None: the
    segment is drawn by its geometry, ``reason`` says why."""

    prediction: Prediction | None = None
    label: SemanticClass | None = None
    # why there is no label (LABEL_REASONS), None when labelled
    reason: str | None = None
    # the treads of a stair flight (semsynth.perception.stairs), 0 for anything else
    treads: int = 0
    # the other segments whose treads make this flight together with its own (a flight in
    # pieces: Pipeline._flights_in_pieces); the merge joins them to it
    pieces: tuple[int, ...] = ()
    # stairs by the network alone, its first steps hidden behind a nearer segment
    # (HIDDEN_FOOT_SHARE): no treads of its own, so it may be the upper part of a flight
    # drawn beside it, which it then joins (Pipeline._join_flights)
    foot_hidden: bool = False


@dataclass
class SynthesisResult:
    """Everything one frame produced; ``pins`` and ``scene`` are what gets written.

    ``segments``, ``labels``, ``objects`` and ``placements`` are the stages' outputs, one
    entry per segment each, in the same order (``objects`` and ``placements`` empty in raw
    mode or when no ground was found)."""

    pins: np.ndarray
    scene: dict[str, Any]
    depth: np.ndarray
    ground: GroundResult
    segmentation: Segmentation | None
    segments: list[SegmentFeatures] = field(default_factory=list)
    labels: list[SegmentLabel] = field(default_factory=list)
    objects: list[SceneObject] = field(default_factory=list)
    placements: list[Placement] = field(default_factory=list)


class Pipeline:
    """The configured pipeline; call :meth:`run` on each frame.

    Parameters mirror ``semsynth synthesize``: ``camera`` a preset name, YAML path or
    Camera; ``pose`` a known pose (from an IMU) or None to estimate it from the ground (NaN height,
    or NaN pitch and roll, for the part that is not known: see ``detect_ground``);
    ``classifier`` "default" (the shipped PointNet), "fusion" (the same with the fusion head
    of semsynth.learning.fusion on top), None (geometry only) or an object
    with ``predict_batch``.
    """

    def __init__(
        self,
        camera: str | Path | Camera = "kinect1",
        device: str | Path | DeviceSpec = "basisr",
        labels: str | Path | LabelSet = "zatout2021",
        ground: str = "dcgd",
        segmentation: str = "fast",
        mode: str = "semantic",
        pose: Pose | None = None,
        classifier: Any = "default",
        prob_threshold: float | None = None,
        near_m: float = NEAR_M,
        far_m: float = FAR_M,
        thresholds: FeatureThresholds | None = None,
        depth_scale: float = DEFAULT_DEPTH_SCALE,
        merge: bool = True,
        walls: bool = True,
    ):
        if ground not in ("dcgd", "ransac"):
            raise InputError(f"unknown ground method {ground!r} (dcgd or ransac)")
        if segmentation not in ("fast", "dbscan"):
            raise InputError(f"unknown segmentation method {segmentation!r} (fast or dbscan)")
        if mode not in ("semantic", "raw"):
            raise InputError(f"unknown mode {mode!r} (semantic or raw)")
        self.classifier = _resolve_classifier(classifier)
        if prob_threshold is None:
            calibrated = getattr(self.classifier, "threshold", None)
            prob_threshold = PROB_THRESHOLD if calibrated is None else float(calibrated)
        if not 0.0 <= prob_threshold <= 1.0:
            raise InputError(f"probability threshold must be in [0, 1], got {prob_threshold}")
        self.camera = resolve_camera(camera)
        # Large frames are read at every step-th pixel: the stages' parameters were measured
        # at VGA, and a finer grid adds pixels, not pins (a basisr pin is ~5 cm at 4 m, a
        # VGA Kinect v1 pixel there 7 mm). Cost then grows no faster than the pixel count.
        self.step = max(1, round(math.sqrt(self.camera.width * self.camera.height / WORK_PIXELS)))
        self.work_camera = _decimated(self.camera, self.step)
        # a 16-bit PNG's units per metre (1000 = millimetres; TUM RGB-D: 5000)
        self.depth_scale = check_depth_scale(depth_scale)
        # join the pieces of one object seen in top view (semsynth.perception.merge)
        self.merge = bool(merge)
        # segment the room's walls apart from what stands against them (perception.walls)
        self.walls = bool(walls)
        self.device = load_device(device)
        self.label_set = labels if isinstance(labels, LabelSet) else load_label_set(labels)
        self.ground_method = ground
        self.segmentation_method = segmentation
        self.mode = mode
        self.pose = pose
        self.prob_threshold = prob_threshold
        self.view = ViewField(near_m, far_m, self.camera.tan_half_hfov)
        self.thresholds = thresholds or FeatureThresholds()
        self.mapper = PinMapper(self.device, self.view)
        params_cls = DCGDParams if ground == "dcgd" else RansacParams
        self.ground_params = params_cls(z_min_m=near_m, z_max_m=far_m)
        # the fast segmentation's neighbour tolerance scales with the pixel footprint
        self.segment_params = SegmentParams(focal_px=self.work_camera.fx)

    def run(self, depth: str | Path | np.ndarray, name: str = "depth") -> SynthesisResult:
        clock = StageClock()
        timing, lap = clock.ms, clock.lap
        warnings: list[str] = []

        depth_m = load_depth(depth, self.camera, name=name, depth_scale=self.depth_scale)
        if self.step > 1:
            depth_m = np.ascontiguousarray(depth_m[:: self.step, :: self.step])
        points_cam = self.work_camera.backproject(depth_m)
        lap("load")

        # the pass-through filter (paper: 800-4000 mm) is the ground stage's range
        ground = detect_ground(
            points_cam, self.work_camera, method=self.ground_method, pose=self.pose, params=self.ground_params,
            depth=depth_m,  # points_cam's z channel, contiguous (faster passes: see detect_ground)
        )
        warnings.extend(ground.warnings)
        lap("ground")

        pose = ground.pose
        segmentation: Segmentation | None = None
        segments: list[SegmentFeatures] = []
        holes_xz = np.empty((0, 2), dtype=np.float32)
        labels: list[SegmentLabel] = []
        objects: list[SceneObject] = []
        placements: list[Placement] = []
        if pose is None:
            warnings.append("no ground found: the camera pose is unknown, so nothing can be placed")
            hint = _depth_scale_hint(depth_m, self.depth_scale, self.ground_params.z_min_m, self.ground_params.z_max_m)
            if hint and isinstance(depth, (str, Path)) and Path(depth).suffix.lower() == ".png":
                warnings.append(hint)  # a .npy frame or an array is in metres: no scale to ask about
            pins = device_levels(blank_frame(self.device), self.device)
            lap("segment")
        else:
            points_g = pose.to_ground(points_cam)
            # a point is finite where its depth is (load_depth refuses inf): the contiguous
            # depth image is tested, not the strided x channel (~8 x slower a pass here)
            occupied = ground.occupied() & np.isfinite(depth_m)
            if ground.hole_mask.any():
                holes_xz = points_g[ground.hole_mask][:, [0, 2]]
            lap("transform")
            # walls segmented apart: furniture against them would join them (perception.walls)
            walls = wall_mask(points_g, occupied, floor=ground.mask) if self.walls else None
            segmentation = segment(
                points_g,
                occupied,
                self.segmentation_method,
                self.segment_params,
                camera_height_m=pose.height_m,
                apart=walls,
            )
            segmentation, stairwells = _add_stairwells(segmentation, ground.hole_mask, points_g)
            lap("segment")
            segments = compute_features(points_g, segmentation, self.thresholds)
            # computed once: the merge keeps these apart, the classification calls them walls
            # (the merge renumbers segments but keeps wall segments whole, unmerged)
            # walls lie in the occupied space, stairwells in the holes: the wall segments are
            # those segment() made of the wall pixels (what _wall_segments counts, uncounted)
            apart = segmentation.apart_ids
            wall_ids = _wall_segments(segmentation, walls) if apart is None else set(apart)
            if self.merge:
                # whole objects: pieces seen in top view joined, floor remnants dropped
                # stairwells lie below the floor; walls were segmented apart on purpose
                merged = merge_pieces(segmentation, segments, keep_apart=set(stairwells) | wall_ids,
                                      thresholds=self.thresholds)
                if merged is not None:
                    segmentation, segments = merged.segmentation, merged.segments
                    stairwells = {int(merged.new_id[k]): t for k, t in stairwells.items()}
                    # kept apart, so whole: a union of pieces each under half on a wall is too
                    wall_ids = {int(merged.new_id[k]) for k in wall_ids if merged.new_id[k] >= 0}
            lap("features")
            labels = self._classify(segments, stairwells, wall_ids, grid=(points_g, segmentation.labels),
                                    floor=ground.mask)
            if self.merge:  # a flight's upper steps, left unlabelled, are the flight's
                segmentation, segments, labels = self._join_flights(segmentation, segments, labels)
            lap("classify")
            if not segments:
                warnings.append("no objects found above the ground")
            if self.mode == "raw":
                pins = raw_pins(
                    points_g[occupied], self.device, self.thresholds.height_m, holes_xz, self.view
                )
            else:
                objects = [self._scene_object(s, lab) for s, lab in zip(segments, labels, strict=True)]
                pins, placements = synthesize_pins(objects, self.device, self.label_set, holes_xz, self.view)
                unshown = sum(p.footprint_pins == 0 for p in placements)
                if unshown:
                    # what no pin shows is no object of this frame (see _drop_unshown)
                    warnings.append(f"{unshown} segment(s) outside the pin area left out")
                    segmentation, segments, labels, objects, placements = _drop_unshown(
                        segmentation, segments, labels, objects, placements)
            pins = device_levels(pins, self.device)
            lap("synthesis")
        clock.total()
        scene = self._scene_dict(name, ground, segments, labels, placements, warnings, timing)
        for w in scene["warnings"]:  # also in scene.json; logged so a caller or the CLI sees them
            logger.warning("%s: %s", name, w)
        return SynthesisResult(
            pins=pins, scene=scene, depth=depth_m, ground=ground, segmentation=segmentation, segments=segments,
            labels=labels, objects=objects, placements=placements,
        )

    # -- stages -------------------------------------------------------------------

    def _classify(
        self, segments: list[SegmentFeatures], stairwells: dict[int, Treads] | None = None,
        walls: set[int] | None = None, grid: tuple[np.ndarray, np.ndarray] | None = None,
        floor: np.ndarray | None = None,
    ) -> list[SegmentLabel]:
        """Semantic label per segment, ``None`` below the probability threshold.

        Stairs first: a segment whose treads make a flight (:func:`find_treads`) is stairs
        when the network says so at any probability, or is unsure of everything else
        (under the threshold) and gives stairs some weight (TREADS_MIN_STAIRS_P: a bench's
        seat over its panel ends, a chair and a toilet made "flights" with p(stairs) <= 0.04);
        a stairwell found below the floor (``stairwells``) is stairs going down. No rule
        hides a flight the network calls stairs. A stairs answer without two treads one
        riser apart is not drawn: a phantom stair misleads a walker as much as a missed one
        (the network called a whiteboard and a cupboard wall stairs at p >= 0.9), unless
        the furniture in front of it hides where its first steps would be: a nearer
        segment under most of its columns, the network all but certain (HIDDEN_FOOT_SHARE,
        HIDDEN_FOOT_MIN_P).

        A stairs answer the treads contradict is read as the network's best other class
        given that it is not stairs: p(c) / (1 - p(stairs)), Bayes' rule with the tread test
        taken as sure, under the same threshold (on the real frames a sofa, a cupboard
        wall and a desk came out as stairs at p = 0.91-0.98; measured on the 8 real frames
        and 120 held-out rendered rooms, benchmarks/real_frames.py: one more furniture
        object right on the real frames, none changed on the rendered ones, no label on
        an ``other`` object). Weights with the explicit ``other`` output: an ``other``
        answer is never drawn as a label (label_reason "other"), whatever its probability.
        There is no rule for tall segments cut by the image's top (walls, curtains): the
        walls are found by their geometry (below), and the rule hid wardrobes the network
        named right at p >= 0.86 (4 of 65 objects of 30 held-out rendered rooms).
        A segment mostly on a room wall (``walls``: perception.walls found the wall by its
        geometry) is not drawn as furniture either (label_reason "wall"), unless its treads
        make a flight: the real Kinect frame's wall came out as stairs at p = 0.97.

        The network is not asked where its answer could change nothing drawn: on walls and
        stairwells (their label hangs on their treads alone: a wall is stairs when its
        treads make a flight, a stairwell always is). On the real Kinect frame that is 2 of
        its 11 segments. Their ``prediction`` is None, so scene.json's ``raw_label`` and
        ``prob`` are null there: null means "not classified", ``label_reason`` says why
        (no_classifier, wall; a stairwell is labelled stairs).

        ``grid``: the ground-frame cloud (H, W, 3) and the segment image the segments came
        from. Where the network is sure of stairs and the segment's points show no flight,
        its treads are looked for again among its level pixels only (:func:`_level_treads`):
        seen from their foot, a flight's risers face the camera and fill the height
        histogram between the treads.
        """
        stairwells = stairwells or {}
        walls = walls or set()
        results: list[Prediction | None] = [None] * len(segments)
        ask = [i for i, s in enumerate(segments) if s.id not in walls and s.id not in stairwells]
        if self.classifier is not None and ask:
            # ground-frame points (y up); the classifier turns them to its +z-up frame. The
            # shipped one skips the views that cannot make a label sure at prob_threshold
            # (Classifier.network_outputs): the same labels, half the network for most clouds
            kw = {"sure_at": self.prob_threshold} if getattr(self.classifier, "skips_views", False) else {}
            preds = self.classifier.predict_batch([segments[i].points for i in ask], frame="ground", **kw)
            for i, r in zip(ask, preds, strict=True):
                results[i] = r
        no_treads = Treads()
        # treads matter only on a wall, or where the network says stairs or is unsure; the
        # clouds looked at all at once (find_treads_many: find_treads' answers, ~0.4 ms less
        # on the real Kinect frame's 10)
        look = [self.classifier is not None and s.id not in stairwells and (
            s.id in walls or (r is not None and (r.label == SemanticClass.STAIRS or r.prob < self.prob_threshold)))
            for s, r in zip(segments, results, strict=True)]
        found = iter(find_treads_many([s.points for s, on in zip(segments, look, strict=True) if on]))
        out: list[SegmentLabel] = []
        seen: list[tuple[Treads, bool]] = []  # each segment's treads, and whether among its level pixels
        for s, r, on in zip(segments, results, look, strict=True):
            wall = s.id in walls
            if s.id in stairwells:
                treads = stairwells[s.id]
            else:
                treads = next(found) if on else no_treads
            relevel = (grid is not None and on and not wall and not treads.flight and not treads.first_step
                       and r is not None and r.label == SemanticClass.STAIRS and r.prob >= self.prob_threshold)
            if relevel:
                treads = _level_treads(*grid, s.id)
            seen.append((treads, relevel))
            hidden = (grid is not None and floor is not None and not wall and not treads.flight
                      and not treads.first_step and r is not None and r.label == SemanticClass.STAIRS
                      and r.prob >= HIDDEN_FOOT_MIN_P
                      and hidden_foot_share(*grid, floor, s.id) >= HIDDEN_FOOT_SHARE)
            label, reason = self._verdict(r, treads, s.id in stairwells, wall, hidden)
            if label == SemanticClass.STAIRS and treads.flight:
                label = resolve_stairs(label, below_floor=treads.direction == "down")
            else:
                label = resolve_stairs(label, below_floor=bool(s.centroid_m[1] < -DROP_BELOW_M))
            out.append(SegmentLabel(prediction=r, label=label, reason=reason,
                                    treads=len(treads.levels_m) if treads.flight else 0,
                                    foot_hidden=hidden and label in FLIGHT_LABELS))
        if grid is not None:
            out = self._flights_in_pieces(segments, out, seen, walls | set(stairwells), grid)
        return _no_furniture_by_flights(segments, out)

    def _flights_in_pieces(
        self, segments: list[SegmentFeatures], labels: list[SegmentLabel], seen: list[tuple[Treads, bool]],
        skip: set[int], grid: tuple[np.ndarray, np.ndarray],
    ) -> list[SegmentLabel]:
        """A flight whose first step lies in another segment than the treads above it.

        A segment the network calls stairs whose treads make a run one riser apart but
        whose nearest tread lies too high over the floor for a flight (find_treads'
        MAX_FIRST_RISERS), or that holds one tread higher than any first step (_upper_run),
        is the upper part of one, or no flight at all. When a segment
        beside it (footprints within FLIGHT_GAP_M) reaching lower holds the steps below,
        the two clouds together make the flight: find_treads on their union (or on their
        level pixels, as _level_treads) finds a flight climbing away from the camera whose
        treads take in the segment's lowest one and go on below it. Then both are that
        flight, stairs up, and the merge joins them. The segment beside it may be an
        unlabelled one or a flight already; not a wall, a stairwell or labelled furniture.
        Seen on new rendered rooms, a decision made on none of them: 1110002 (RealSense,
        behind a toilet: the first tread, 0.27 m, on the stringer's piece, the next three
        0.46-0.82 m apart), 1140014 (Kinect v2, open risers: the first tread, 0.23 m, with
        the stringers' feet, network put_in p = 0.57; three treads above at p = 1.00), and
        1150050 (Kinect v2, a turning flight: its first treads a flight already, its upper
        run beside it at p = 0.78, the flight's largest piece: the level pixels of a piece the
        network is unsure of are read only beside a flight already drawn); then one tread on design
        seed 970002 (RealSense, dark treads: 0.44 m in the stairs piece, p = 1.00, the first,
        0.26 m, in a piece beside it). Measured in docs/REAL_ROOMS.md ("A flight in pieces")."""
        out = list(labels)
        for k, (s, lab) in enumerate(zip(segments, labels, strict=True)):
            r = lab.prediction
            if r is None or r.label != SemanticClass.STAIRS or lab.label in FLIGHT_LABELS or s.id in skip:
                continue
            treads, relevel = seen[k]
            # the level pixels (a pass over the segment's box: ~10-20 ms for a wall-sized one)
            # only where the network is sure of stairs, as for _level_treads above, or beside
            # a flight already drawn (its first treads seen, the network sure of them): on the
            # real Kinect frame the wall and curtain behind the chair (stairs at p = 0.79, no
            # flight on the frame) cost 55 ms a frame in three such passes and made no flight
            sure = r.prob >= self.prob_threshold
            if not _upper_run(treads) and (relevel or not (sure or any(o.label == SemanticClass.STAIRS_UP for o in out))):
                continue  # no run of its own, and no level pixels to read: the pieces beside it are not asked
            # the pieces it could continue into, before its level pixels are looked at (~4 ms)
            near = [j for j, n in enumerate(segments) if j != k and n.id not in skip
                    and (out[j].label is None and out[j].reason in ("below_threshold", "stairs_without_treads")
                         or out[j].label == SemanticClass.STAIRS_UP) and footprints_within(s, n)]
            if not near:
                continue
            flight = {j for j in near if out[j].label == SemanticClass.STAIRS_UP}
            if not _upper_run(treads) and not relevel and (sure or flight):
                treads = _level_treads(*grid, s.id)
            if not _upper_run(treads):
                continue
            lowest = treads.levels_m[0]
            near = [j for j in near if segments[j].min_y_m < lowest - RISER_M[0] / 2]
            for j in sorted(near, key=lambda j: -segments[j].n_points):
                n = segments[j]
                both = find_treads(np.concatenate([s.points, n.points]))
                if not _continues(both, lowest) and (sure or j in flight):
                    both = _level_treads(*grid, (s.id, n.id))
                if not _continues(both, lowest):
                    continue
                count = len(both.levels_m)
                out[k] = dataclasses.replace(lab, label=SemanticClass.STAIRS_UP, reason=None, treads=count,
                                             pieces=(*lab.pieces, n.id))
                if out[j].label is None:
                    out[j] = dataclasses.replace(out[j], label=SemanticClass.STAIRS_UP, reason=None, treads=count)
                break
        return out

    def _join_flights(
        self, segmentation: Segmentation, segments: list[SegmentFeatures], labels: list[SegmentLabel],
    ) -> tuple[Segmentation, list[SegmentFeatures], list[SegmentLabel]]:
        """The pieces beyond and above a flight labelled stairs going up, left unlabelled
        (under the threshold, or stairs without treads of their own), joined to it
        (:func:`~semsynth.perception.merge.absorb_into_flights`): the flight is drawn whole,
        as stairs, instead of its first steps and blobs of unlabelled height beyond them."""
        up = {s.id for s, lab in zip(segments, labels, strict=True) if lab.label == SemanticClass.STAIRS_UP}
        if not up:
            return segmentation, segments, labels
        loose = {s.id for s, lab in zip(segments, labels, strict=True)
                 if lab.label is None and lab.reason in ("below_threshold", "stairs_without_treads")}
        # a flight whose foot is hidden, beside one whose treads are seen, is its upper part
        # more likely than a flight of its own: it joins that one when it lies beyond it
        # (the merge's test); one that does not stays a flight of its own
        hidden = {s.id for s, lab in zip(segments, labels, strict=True) if lab.foot_hidden and s.id in up}
        if hidden and up - hidden:
            up, loose = up - hidden, loose | hidden
        pieces = {s.id: lab.pieces for s, lab in zip(segments, labels, strict=True) if lab.pieces}
        res = absorb_into_flights(segmentation, segments, up, loose, self.thresholds, pieces=pieces)
        if res is None:
            return segmentation, segments, labels
        out: list[SegmentLabel | None] = [None] * len(res.segments)
        rank: list[tuple[bool, bool, float]] = [(False, False, 0.0)] * len(res.segments)
        for s, lab in zip(segments, labels, strict=True):
            k = int(res.new_id[s.id])
            # a joined flight keeps the flight's label; of a flight in pieces (several labelled
            # stairs up), the one the network is surest is stairs (scene.json's raw_label, prob)
            p = lab.prediction
            r = (s.id in up, p is not None and p.label == SemanticClass.STAIRS, 0.0 if p is None else float(p.prob))
            if k >= 0 and (out[k] is None or r > rank[k]):
                out[k], rank[k] = dataclasses.replace(lab, pieces=()), r  # the old ids are gone
        return res.segmentation, res.segments, out

    def _verdict(
        self, r: Prediction | None, treads: Treads, stairwell: bool, wall: bool = False,
        foot_hidden: bool = False,
    ) -> tuple[SemanticClass | None, str | None]:
        """(label, why not) for one segment; see :meth:`_classify`."""
        if stairwell:
            return SemanticClass.STAIRS, None  # treads below the floor: nothing else lies there
        if self.classifier is None:
            return None, "no_classifier"
        if wall:  # the room's wall by its geometry: stairs only by its treads (not classified)
            return (SemanticClass.STAIRS, None) if treads.flight else (None, "wall")
        if r is None:  # a classifier that gave no answer for it
            return None, "no_classifier"
        sure = r.prob >= self.prob_threshold
        stairs_p = r.probs.get(SemanticClass.STAIRS, 0.0)
        if treads.flight and (r.label == SemanticClass.STAIRS or (not sure and stairs_p >= TREADS_MIN_STAIRS_P)):
            return SemanticClass.STAIRS, None
        if r.label == SemanticClass.OTHER:  # a model with the other output: never drawn, sure or not
            return None, "other"
        if not sure:
            return None, "below_threshold"
        if r.label == SemanticClass.STAIRS:
            # sure it is stairs and a first step is seen (a noisy sensor can blur the treads
            # above it: RealSense at 3 m, sigma 3.7 cm): stairs; a wall or a cupboard front
            # has no level surface one riser off the floor
            if treads.first_step or foot_hidden:
                return SemanticClass.STAIRS, None
            # not stairs by its geometry: the best other class given that (see _classify)
            rest = {c: p for c, p in r.probs.items() if c != SemanticClass.STAIRS}
            alt = max(rest, key=rest.__getitem__)
            given = rest[alt] / max(1e-9, 1.0 - r.probs[SemanticClass.STAIRS])
            if alt != SemanticClass.OTHER and given >= self.prob_threshold:
                return SemanticClass(alt), None
            return None, "stairs_without_treads"
        return SemanticClass(r.label), None

    def _scene_object(self, s: SegmentFeatures, lab: SegmentLabel) -> SceneObject:
        return SceneObject(
            id=int(s.id),
            semantic_class=lab.label,
            height_class=int(s.height_class),
            area_class=int(s.area_class),
            footprint_m=s.footprint_m,
            centroid_m=s.centroid_m,
            drop=bool(s.centroid_m[1] < -DROP_BELOW_M),
        )

    def _scene_dict(
        self,
        name: str,
        ground: GroundResult,
        segments: list[SegmentFeatures],
        labels: list[SegmentLabel],
        placements: list[Placement],
        warnings: list[str],
        timing: dict[str, float],
    ) -> dict[str, Any]:
        pose = ground.pose
        plane = None if ground.plane is None else [round(float(v), 6) for v in ground.plane]
        seg_dicts = []
        for i, s in enumerate(segments):
            lab = labels[i] if i < len(labels) else SegmentLabel()
            pred = lab.prediction
            place = placements[i] if placements else None
            if place is None:
                rc = np.rint(self.mapper.to_pin(s.centroid_m[[0, 2]][None])[0]).astype(int)
                pin = [int(rc[0]), int(rc[1])]
                footprint_pins = None
            else:
                pin = None if place.pin is None else [int(place.pin[0]), int(place.pin[1])]
                footprint_pins = place.footprint_pins
                warnings.extend(f"segment {s.id}: {w}" for w in place.warnings)
            seg_dicts.append(
                {
                    "id": int(s.id),
                    "label": None if lab.label is None else str(lab.label),
                    "label_reason": lab.reason,
                    "raw_label": None if pred is None else str(pred.label),
                    "fine_label": None if pred is None or pred.fine_label is None else str(pred.fine_label),
                    "prob": None if pred is None else float(pred.prob),
                    "treads": lab.treads,
                    "n_points": int(s.n_points),
                    "height_m": round(float(s.height_m), 4),
                    "area_m2": round(float(s.area_m2), 4),
                    "height_class": int(s.height_class),
                    "area_class": int(s.area_class),
                    # tolist: Python floats in one call, not a numpy scalar per coordinate
                    # (the same values; ~0.3 ms a frame of 11 segments here)
                    "centroid_m": [round(v, 4) for v in np.asarray(s.centroid_m, dtype=np.float64).tolist()],
                    "footprint_m": [[round(x, 4), round(z, 4)]
                                    for x, z in np.asarray(s.footprint_m, dtype=np.float64).reshape(-1, 2).tolist()],
                    "pin": pin,
                    "footprint_pins": footprint_pins,
                }
            )
        return {
            "schema_version": SCHEMA_VERSION,
            "semsynth_version": __version__,
            "source": str(name),
            "camera": {
                **self.camera.to_dict(),
                # the stages ran on every step-th pixel (1 up to ~WORK_PIXELS)
                "step": self.step,
                "height_m": None if pose is None else round(float(pose.height_m), 4),
                "pitch_deg": None if pose is None else round(float(pose.pitch_deg), 3),
                "roll_deg": None if pose is None else round(float(pose.roll_deg), 3),
                "estimated": bool(ground.estimated),
            },
            "ground": {
                "method": ground.method,
                "found": bool(ground.found),
                "pixels": int(np.count_nonzero(ground.mask)),
                "hole_pixels": int(np.count_nonzero(ground.hole_mask)),
                "plane": plane,
            },
            "device": {
                "name": self.device.name,
                "rows": self.device.rows,
                "cols": self.device.cols,
                "pitch_mm": self.device.pitch_mm,
                "levels": self.device.n_levels,
                "view_m": [self.view.near_m, self.view.far_m],
            },
            "labels": self.label_set.name,
            "mode": self.mode,
            "segmentation": self.segmentation_method,
            "prob_threshold": self.prob_threshold,
            "warnings": warnings,
            "timing_ms": timing,
            "segments": seg_dicts,
        }


def _wall_segments(segmentation: Segmentation, walls: np.ndarray | None) -> set[int]:
    """Ids of the segments with at least half of their pixels on a wall (perception.walls)."""
    if walls is None or segmentation.n_segments == 0 or not walls.any():
        return set()
    lab = segmentation.labels
    ok = lab >= 0
    n = segmentation.n_segments
    total = np.bincount(lab[ok], minlength=n)
    on = np.bincount(lab[ok & walls], minlength=n)
    return {int(k) for k in np.flatnonzero(on * 2 >= np.maximum(total, 1)) if total[k] > 0}


def _drop_unshown(
    segmentation: Segmentation, segments: list[SegmentFeatures], labels: list[SegmentLabel],
    objects: list[SceneObject], placements: list[Placement],
) -> tuple[Segmentation, list[SegmentFeatures], list[SegmentLabel], list[SceneObject], list[Placement]]:
    """The segments that reach the pin area, renumbered 0..k-1 in their order (by size).

    A segment whose footprint covers no pin (synthesize_pins: "outside the pin area") is
    not drawn, so it is not described either: the pass-through range (0.8-4.0 m) is taken
    along the camera's axis, the pin area along the floor, and a camera pitched down keeps
    things nearer than 0.8 m on the floor (7scenes_redkitchen_000000: a chair's back rail
    0.62 m ahead, the chair's largest piece, stood for the chair in scene.json and
    segments.png while only its seat was drawn). Its pixels leave segments.png, as those of
    a segment the features stage drops."""
    keep = [i for i, p in enumerate(placements) if p.footprint_pins > 0]
    new_of = {segments[i].id: k for k, i in enumerate(keep)}
    lut = np.full(segmentation.n_segments + 1, -1, dtype=np.int32)  # the last entry: label -1
    for old, new in new_of.items():
        lut[old] = new
    sizes = None
    if segmentation.sizes is not None and len(segmentation.sizes) == segmentation.n_segments:
        sizes = np.asarray(segmentation.sizes)[[segments[i].id for i in keep]]
    seg = Segmentation(lut.take(np.asarray(segmentation.labels)), segmentation.method, len(keep), sizes)
    feats = [dataclasses.replace(segments[i], id=k) for k, i in enumerate(keep)]
    objs = [dataclasses.replace(objects[i], id=k) for k, i in enumerate(keep)]
    places = []
    for k, i in enumerate(keep):
        place = placements[i]
        place.id = k
        places.append(place)
    return seg, feats, [labels[i] for i in keep], objs, places


def _decimated(camera: Camera, step: int) -> Camera:
    """The camera seen through every ``step``-th pixel (pixel (i, j) is full pixel (step i, step j))."""
    if step == 1:
        return camera
    return Camera(
        fx=camera.fx / step,
        fy=camera.fy / step,
        cx=camera.cx / step,
        cy=camera.cy / step,
        width=-(-camera.width // step),
        height=-(-camera.height // step),
        name=f"{camera.name}/{step}",
    )


def _add_stairwells(
    segmentation: Segmentation, hole_mask: np.ndarray, points_g: np.ndarray
) -> tuple[Segmentation, dict[int, Treads]]:
    """Stairs going down as segments of their own: each patch of hole pixels whose points
    make a descending flight (treads one riser, two risers, ... below the floor) gets the
    next segment id. Other holes stay holes. Returns the segmentation and the flights by id.

    Patches first as the hole pixels connect; then, where no flight was found there, the
    hole pixels that connect through pixels without a reading, whose level test also looks
    across them (level_mask's ``fill``). A pixel without a reading is unknown, not the
    hole's edge: a stereo sensor's blotches cut a flight into patches too narrow for a
    stairwell each (rendered room 980028, RealSense: 0.53 and 0.41 m), and on a dark flight
    it keeps one pixel in four or five (the RealSense model's dark objects: 910028, 940046,
    20-25 % of the flight's pixels), in patches of a few pixels each, whose neighbours two
    rows or ten columns away mostly have no reading. Only as a second pass: the pit walls
    and floor beyond that the wider patches take in bury the treads of some flights the
    first pass finds (960046, RealSense: alone, it found 2 of its 3 treads), and looking
    across missing readings makes more of a far pit wall level under the RealSense noise
    (a 0.32 m pit at 3.1 m, pit room 961053: a second "tread" 0.12 m down). Measured on the
    rendered rooms 910000, 920000 and 940000-980000 (60 each; 133 flights): the two passes
    find 3 more stairwells (these three) and lose none, no stairs on the 280 frames without
    them nor on 240 pit rooms (benchmarks/ground_rooms.py's pit_room, seeds 951000-981059);
    the bridged pass alone found one more and lost 960046, the fill alone changed nothing."""
    import cv2

    if hole_mask is None or np.count_nonzero(hole_mask) < MIN_STAIRWELL_PX:
        return segmentation, {}
    found: dict[int, Treads] = {}
    labels = segmentation.labels
    sizes = None if segmentation.sizes is None else list(segmentation.sizes)
    nseg = segmentation.n_segments
    # both passes within the box of all hole pixels (the first pass's patches are the same;
    # the second's unseen pixels bridge inside it): over whole frames, and each patch
    # smoothed again for the 1-row step, the two passes took ~1.7 x one pass's time on the
    # stairwell frames of rendered rooms 910000-910059 (4 alternating runs on a busy
    # 2-core machine); so, about one pass's (ratios 0.7-2.0 there, median ~1.0)
    rows, cols = np.flatnonzero(hole_mask.any(axis=1)), np.flatnonzero(hole_mask.any(axis=0))
    oy, ox = int(rows[0]), int(cols[0])
    win = np.s_[oy : int(rows[-1]) + 1, ox : int(cols[-1]) + 1]
    holes, pts = hole_mask[win], points_g[win]
    first: np.ndarray | None = None  # the first pass's patch of each hole pixel
    for bridged in (False, True):
        mask = holes | ~np.isfinite(pts[..., 2]) if bridged else holes
        n, comp, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        held = np.bincount(comp[holes], minlength=n)  # hole pixels per patch
        held[0] = 0  # the background
        if first is None:
            first, n_first = comp[holes], n
        else:
            # a patch that bridges nothing (its hole pixels one patch of the first pass) was
            # tested there, and one holding a flight found then is done
            pairs = np.unique(comp[holes].astype(np.int64) * n_first + first)
            held[np.bincount(pairs // n_first, minlength=n) <= 1] = 0
            held[np.unique(comp[labels[win] >= segmentation.n_segments])] = 0
        for k in np.flatnonzero(held >= MIN_STAIRWELL_PX).tolist():
            x0, y0, w, h = (int(v) for v in stats[k, :4])
            box = np.s_[y0 : y0 + h, x0 : x0 + w]
            pix = np.zeros_like(holes)
            pix[box] = (comp[box] == k) & holes[box] & (labels[win][box] < 0)
            if bridged:  # the crop: the hole pixels' box, not the unseen pixels' around them
                r, c = np.nonzero(pix[box])
                y0, x0 = y0 + int(r.min()), x0 + int(c.min())
                h, w = int(r.max()) - int(r.min()) + 1, int(c.max()) - int(c.min()) + 1
            crop = np.s_[y0 : y0 + h, x0 : x0 + w]
            smooth = level_cloud(pts[crop], fill=bridged)  # smoothed once for every step
            for step in STAIRWELL_STEPS_PX:
                level = level_mask(smooth, step=step, smooth=None) & pix[crop]
                tp = pts[crop][level]
                treads = find_treads(tp, below_floor=True)
                if treads.flight:
                    break
            if not treads.flight:
                # treads one row tall each fail any level test: the walk down each column
                # (descent_mask), on the smoothed heights, whose levels stand out where the
                # raw flying pixels blur them (see DESCENT_CAP_ROWS for what it was measured on)
                walk = smooth if not bridged else level_cloud(pts[crop])
                treads = find_treads(walk[descent_mask(walk, pix[crop])], below_floor=True)
                if not even_flight(treads):  # a weaker test: it must see more (even_flight)
                    continue
                # the footprint from the whole walk: a landing seen as deep as it is ends the
                # flight there (flight_footprint's LANDING_DEPTH), not one run past it
                tp = walk[descent_mask(walk, pix[crop], cap=h)]
            if not treads.flight:
                continue
            # the flight is the hole's part over its treads (their top view: from the top tread's
            # near edge to one run past the bottom one's, 5 cm off the side walls), no deeper than
            # its lowest tread: not the pit's far walls nor a landing beyond (flight_footprint)
            foot = flight_footprint(tp, treads, wall_m=STAIRWELL_WALL_M)
            with np.errstate(invalid="ignore"):
                pix &= foot.contains(pts)
                pix &= pts[..., 1] >= min(treads.levels_m) - LEVEL_BAND_M
            if not found:
                labels = labels.copy()
            labels[win][pix] = nseg
            found[nseg] = treads
            if sizes is not None:
                sizes.append(int(np.count_nonzero(pix & np.isfinite(pts[..., 1]))))
            nseg += 1
    if not found:
        return segmentation, {}
    return Segmentation(labels, segmentation.method, nseg, None if sizes is None else np.asarray(sizes),
                        segmentation.apart_ids), found


def _depth_scale_hint(depth_m: np.ndarray, depth_scale: float, z_min_m: float, z_max_m: float) -> str | None:
    """Where no floor was found in a PNG frame: a line asking about the depth scale when its
    median reading lies outside the pass-through range (the paper's 0.8-4.0 m). The usual
    cause is a wrong scale: a TUM frame (5,000 units a metre) read as millimetres comes out
    5 x too far, a millimetre frame given --depth-scale 5000 5 x too near (the real frame
    tum_open3d read both ways: median 2.42 m right, 0.48 m at 5000)."""
    read = depth_m[np.isfinite(depth_m)]
    if read.size == 0:
        return None
    median = float(np.median(read))
    if z_min_m <= median <= z_max_m:
        return None
    return (f"the median reading is {median:.2f} m, outside the {z_min_m:g}-{z_max_m:g} m range: is the depth "
            f"scale right ({depth_scale:g} PNG units a metre; --depth-scale 1000 for millimetres, 5000 for TUM)?")


def _no_furniture_by_flights(segments: list[SegmentFeatures], labels: list[SegmentLabel]) -> list[SegmentLabel]:
    """A stairs answer drawn as the best other class given "not stairs" (no tread of its
    own seen, Pipeline._verdict) is left unlabelled where a flight is drawn beside it
    (footprints within merge.FLIGHT_GAP_M): the flight contradicts the premise, and a
    furniture label on a flight's side is the wrong label a walker can least afford.
    No value tuned: on the 28 rendered sets of the README's table (1,680 rooms) the one
    such segment beside a flight was that flight's side (1460038, RealSense: stairs at
    p = 0.955, drawn put_on beside the flight's first steps); elsewhere the fallback stands
    (the real kv2 living room's sofa, sit)."""
    flights = [s for s, lab in zip(segments, labels, strict=True)
               if lab.label in FLIGHT_LABELS]
    if not flights:
        return labels
    out = list(labels)
    for k, (s, lab) in enumerate(zip(segments, labels, strict=True)):
        r = lab.prediction
        if (r is None or r.label != SemanticClass.STAIRS or lab.label is None
                or lab.label in FLIGHT_LABELS):
            continue
        if any(footprints_within(f, s) for f in flights):
            out[k] = dataclasses.replace(lab, label=None, reason="stairs_without_treads")
    return out


def _upper_run(treads: Treads) -> bool:
    """Treads one riser apart (two or more) that are no flight only because the nearest
    lies too high over the floor (find_treads' MAX_FIRST_RISERS), or one tread higher than
    any first step (RISER_M[1]): a flight's upper part."""
    if treads.flight or not treads.levels_m:
        return False
    if treads.riser_m is not None and len(treads.levels_m) >= 2:
        return treads.levels_m[0] > MAX_FIRST_RISERS * treads.riser_m
    return len(treads.levels_m) == 1 and treads.levels_m[0] > RISER_M[1]


def _continues(treads: Treads, lowest_m: float) -> bool:
    """``treads`` make a flight up, climbing away from the camera, that takes in a tread at
    ``lowest_m`` (within find_treads' LEVEL_BAND_M) and goes on below it (half the least
    riser lower at least): the flight a piece's upper run belongs to (_flights_in_pieces)."""
    if not treads.flight or treads.direction != "up" or not _climbs_away(treads):
        return False
    return (treads.levels_m[0] < lowest_m - RISER_M[0] / 2
            and any(abs(v - lowest_m) <= LEVEL_BAND_M for v in treads.levels_m))


def _climbs_away(treads: Treads) -> bool:
    """Seen from the floor, a flight's top tread lies farther from the camera than its first
    (top view; see _level_treads)."""
    near, far = (float(np.hypot(*treads.centres_m[k])) for k in (0, -1))
    return far > near


def _level_treads(points_g: np.ndarray, seg_labels: np.ndarray, seg_id: int | tuple[int, ...]) -> Treads:
    """find_treads on the level pixels of one segment (stairs.level_mask over its box): a
    flight seen from its foot shows its risers, and under stereo noise their pixels bury
    the treads' peaks (rendered rooms 950038 and 980056, RealSense at 2.6-3.9 m: risers
    between every tread, a tread's window 2.2 x its ring, under find_treads' PEAK_GAIN;
    the network called both stairs at p = 1.00). The level test drops the risers, as it
    drops a stairwell's walls. Only segments the network is sure are stairs and whose
    points show no flight are looked at again (Pipeline._classify). Measured on the
    rendered rooms 910000, 920000 and 940000-980000 (60 each; 133 flights, 280 frames
    without stairs, nothing else changed) and the 8 real frames: asked of 3 rendered
    segments (all on flights; 950038 and 980056 found, 970002's upper steps not) and 3 real
    ones (built-in cupboards: a "flight" coming nearer, refused below; a whiteboard and a
    workbench: no flight). ``seg_id``: one id, or several looked at as one cloud."""
    on = seg_labels == seg_id if isinstance(seg_id, int) else np.isin(seg_labels, seg_id)
    rows, cols = np.nonzero(on)
    if rows.size == 0:
        return Treads()
    box = np.s_[int(rows.min()) : int(rows.max()) + 1, int(cols.min()) : int(cols.max()) + 1]
    level = level_mask(points_g[box]) & on[box]
    treads = find_treads(points_g[box][level])
    if treads.flight:
        # seen from the floor, a flight's higher treads lie farther from the camera: built-in
        # cupboards on a side wall (real frame pcl_office1, p = 0.91 stairs) gave three
        # "treads" 0.19-0.21 m apart whose centres came 0.43 m nearer, the flights 0.78 and
        # 0.65 m farther (950038, 980056)
        if not _climbs_away(treads):
            return Treads(treads.levels_m, treads.centres_m, why="the top tread lies nearer than the first one",
                          riser_m=treads.riser_m)
        return treads
    # only a flight counts here: a first step among the level pixels alone is no evidence
    # the segment's own points lacked (the cupboards' plinth is one)
    return Treads(treads.levels_m, treads.centres_m, why=treads.why, riser_m=treads.riser_m)


@functools.lru_cache(maxsize=1)
def _default_classifier() -> Any:
    """The shipped classifier, loaded once per process: reading and folding the weights
    costs ~25 ms, more than a frame (synthesize() used to pay it on every call). The
    classifier is only read after loading (inference), so sharing it is safe."""
    from semsynth.learning.classify import load_default

    return load_default()


@functools.lru_cache(maxsize=1)
def _fusion_classifier() -> Any:
    """The shipped classifier with the fusion head on (semsynth.learning.fusion), loaded once."""
    from semsynth.learning.classify import load_default

    return load_default(fusion=True)


def _resolve_classifier(classifier: Any) -> Any:
    if classifier is None or classifier is False:
        return None
    if isinstance(classifier, str):
        if classifier not in ("default", "fusion"):
            raise InputError(f"unknown classifier {classifier!r} (use 'default', 'fusion' or none)")
        return _default_classifier() if classifier == "default" else _fusion_classifier()
    if not hasattr(classifier, "predict_batch"):
        raise InputError("classifier must have a predict_batch(clouds, frame='ground') method")
    return classifier


def synthesize(
    depth: str | Path | np.ndarray, camera: str | Path | Camera = "kinect1", **kwargs: Any
) -> SynthesisResult:
    """Run the whole pipeline on one frame; keyword arguments are :class:`Pipeline`'s."""
    return Pipeline(camera=camera, **kwargs).run(
        depth, name=str(depth) if isinstance(depth, (str, Path)) else "depth"
    )

"""The stream pipeline: frames in, fused tracks and refresh-aware display updates out.

:class:`StreamProcessor` runs the per-frame stages of :class:`semsynth.pipeline.Pipeline`
(ground, segmentation, features, classification, synthesis) with the temporal stages of
:mod:`semsynth.stream.tracking` between them and :mod:`semsynth.stream.updates` after them.
What differs from per-frame mode, and why:

* the pose is smoothed and kept through frames without ground (tracking.PoseTracker);
* objects are tracks in a world frame; the synthesis draws each confirmed track's shown
  footprint, moved into this frame's view, so pins stay put while the object does;
* classification is spent where evidence is missing: up to ``max_classify`` segments per
  frame, undecided tracks first, then tracks without a label, labelled ones re-checked every
  ``recheck_frames`` frames
  (the classifier is most of a frame's time; a label decided over 2+ frames needs no new
  vote every frame);
* holes (drop-offs) are fused in a world grid: a cell shows as a hole when it was one in two
  of the last three frames.

:func:`run_stream` drives a :class:`~semsynth.stream.sources.Source` through it and writes
``frames.jsonl``, the final scene (as ``semsynth synthesize`` does), a video, and
``display_updates.npz`` (every redraw's time and frame: what ``SemSynth/TactileStreamExplore-v0``
plays back).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from semsynth.classes import SemanticClass
from semsynth.errors import InputError
from semsynth.perception.camera import Camera
from semsynth.perception.features import compute_features
from semsynth.perception.ground import detect_ground, track_ground
from semsynth.perception.merge import merge_pieces
from semsynth.perception.segment import segment
from semsynth.perception.walls import wall_mask
from semsynth.pipeline import (
    DROP_BELOW_M,
    Pipeline,
    SegmentLabel,
    StageClock,
    SynthesisResult,
    _add_stairwells,
    _wall_segments,
)
from semsynth.stream.sources import Source
from semsynth.stream.tracking import (
    EvidenceParams,
    Observation,
    PoseTracker,
    Track,
    Tracker,
    WorldPose,
    top_view_points,
)
from semsynth.stream.updates import Update, UpdateParams, UpdateScheduler
from semsynth.tactile.scene import SceneObject
from semsynth.tactile.synthesis import FOOTPRINT, HOLE, PinMapper, blank_frame, device_levels, synthesize_pins

# hole-map cells are keyed x_index * _CELL_SPAN + z_index, both shifted by _CELL_OFFSET to be
# positive: +-2^20 cells of 5 cm is +-52 km of walk
_CELL_OFFSET = 1 << 20
_CELL_SPAN = 1 << 21


@dataclass(frozen=True)
class StreamParams:
    """Stream-only settings (each default with its reason)."""

    # 3 segments per frame: a frame of the rendered walks holds 3-8 segments; classifying 3
    # keeps the classifier at ~1/4 of a frame's time (measured by benchmarks/stream.py)
    max_classify: int = 3
    recheck_frames: int = 10  # a decided track gets a new vote every 10th frame (0.7 s at 15 Hz)
    hole_cell_m: float = 0.05  # world grid of the hole map
    hole_votes: int = 2  # of the last 3 frames
    # with a kept pose (no ground in the frame), points this far above / below the floor are
    # occupied / a hole (the ground stage's own tolerance is its business; 5 cm is 2 sigma of
    # Kinect v1 noise at 4 m, as DROP_BELOW_M)
    kept_pose_tolerance_m: float = DROP_BELOW_M
    # raised pins new in the corridor make a redraw urgent from this many (after a 2 x 2
    # opening): 6 pins is a 2 x 3 patch, 5-8 mm on these devices, the size of a finger pad's
    # contact; fewer is what footprint edges and odometry error leave (rendered walks)
    min_fresh_pins: int = 6
    # the floor is refitted from the previous frame's plane (perception.ground.track_ground)
    # and searched for afresh (DCGD) on every 10th frame (0.7 s at 15 Hz), on the first, and
    # whenever the refit is refused: a wrong lock lasts at most that long. The search is ~4 ms
    # of a VGA frame; 0 searches every frame. 10 is chosen, not tuned: against searching every
    # frame it gave the same flips, labels and latencies on two walks (seed 20, 1.0 m/s, both
    # rooms) and on the 18 held-out walks of benchmarks/stream.py 23 flips as before (README)
    full_ground_every: int = 10


@dataclass
class StreamFrameResult:
    """What one frame produced: the JSON line, the target pins and the update sent (if any)."""

    record: dict[str, Any]
    target: np.ndarray  # device levels
    source_pins: np.ndarray  # pipeline levels (-1..5)
    update: Update | None
    world: WorldPose | None
    tracks: list[Track]
    segmentation: Any = None
    segments: list = field(default_factory=list)
    ground: Any = None
    depth: np.ndarray | None = None
    timing_ms: dict[str, float] = field(default_factory=dict)


class StreamProcessor:
    """One stream's state: pose, tracks, hole map, the device's scheduler."""

    def __init__(self, camera: str | Path | Camera = "kinect1", device: str = "basisr", labels: str = "zatout2021",
                 classifier: Any = "default", params: StreamParams | None = None,
                 update_params: UpdateParams | None = None, partial: bool = True,
                 evidence: EvidenceParams | None = None, **pipeline_kwargs: Any):
        self.pipe = Pipeline(camera=camera, device=device, labels=labels, classifier=classifier, **pipeline_kwargs)
        self._pipes: dict[tuple, Pipeline] = {self._cam_key(self.pipe.camera): self.pipe}
        self._pipe_kwargs = dict(device=self.pipe.device, labels=self.pipe.label_set, **pipeline_kwargs)
        self.p = params or StreamParams()
        self.device = self.pipe.device
        self.poses = PoseTracker()
        self.tracker = Tracker(evidence=evidence)
        self.scheduler = UpdateScheduler(self.device, update_params, partial=partial)
        self.mapper = PinMapper(self.device, self.pipe.view)
        self._holes: deque[np.ndarray] = deque(maxlen=3)  # each frame's hole cells (keys)
        self._frame_i = 0
        # (camera key, the last frame's floor plane) for track_ground, and frames since a search
        self._floor: tuple[tuple, np.ndarray] | None = None
        self._since_search = 0
        up = self.scheduler.p
        xz = self.mapper.to_ground(np.argwhere(np.ones((self.device.rows, self.device.cols), bool)))
        corridor = (np.abs(xz[:, 0]) <= up.corridor_half_m) & (xz[:, 1] <= up.corridor_far_m)
        self.corridor = corridor.reshape(self.device.rows, self.device.cols) & self.device.active_mask()
        self._on_device: set[int] = set()
        self._sent_raised_w: np.ndarray | None = None  # world [x, z] of the raised pins last sent

    @staticmethod
    def _cam_key(c: Camera) -> tuple:
        return (c.fx, c.fy, c.cx, c.cy, c.width, c.height)

    def _pipeline_for(self, camera: Camera | None) -> Pipeline:
        if camera is None:
            return self.pipe
        key = self._cam_key(camera)
        if key not in self._pipes:
            self._pipes[key] = Pipeline(camera=camera, classifier=self.pipe.classifier, **self._pipe_kwargs)
        return self._pipes[key]

    # ------------------------------------------------------------------ one frame
    def process(self, depth: np.ndarray, t: float, index: int, camera: Camera | None = None,
                name: str = "depth", trusted: bool = False) -> StreamFrameResult:
        """Process one frame at time ``t`` (s). ``trusted``: ``depth`` is float32 metres with NaN
        for no reading, already checked (what a :class:`Source` yields): the checks are skipped."""
        from semsynth.io.depthio import load_depth

        clock = StageClock()
        timing, lap = clock.ms, clock.lap

        pipe = self._pipeline_for(camera)
        warnings: list[str] = []
        full = pipe.camera
        if trusted and isinstance(depth, np.ndarray) and depth.dtype == np.float32 \
                and depth.shape == (full.height, full.width):
            depth_m = depth  # a source's frame: already checked and in metres with NaN = none
        else:
            depth_m = load_depth(depth, full, name=name)
        cam = pipe.work_camera  # large frames go at every step-th pixel, as in Pipeline.run
        if pipe.step > 1:
            depth_m = np.ascontiguousarray(depth_m[:: pipe.step, :: pipe.step])
        ground = self._ground(depth_m, cam, pipe)
        pose, own, w = self.poses.update_ground(ground.pose if ground.found else None)
        warnings.extend(w)
        lap("ground")
        segmentation, segments = None, []
        world = None
        holes_xz = np.empty((0, 2))
        if pose is None:
            warnings.append("no ground found yet: the camera pose is unknown, nothing can be placed")
            tracks: list[Track] = []
        else:
            points_g = ground_points(depth_m, cam, pose)
            valid = np.isfinite(points_g[..., 0])
            if own:
                occupied = ground.occupied() & valid
                hole_mask = ground.hole_mask
                floor = ground.mask
            else:
                tol = self.p.kept_pose_tolerance_m
                in_range = ground.in_range if ground.in_range is not None else valid
                with np.errstate(invalid="ignore"):
                    occupied = in_range & valid & (points_g[..., 1] > tol)
                    hole_mask = in_range & valid & (points_g[..., 1] < -tol)
                floor = in_range & valid & ~occupied & ~hole_mask
            top = top_view_points(points_g, occupied)
            world = self.poses.update_motion(pose, own, top)
            if not world.registered and index > 0:
                warnings.append("heading predicted (too little structure to register the top view)")
            lap("pose")
            walls = wall_mask(points_g, occupied, floor=floor) if pipe.walls else None  # as Pipeline.run
            segmentation = segment(points_g, occupied, pipe.segmentation_method, pipe.segment_params,
                                   camera_height_m=pose.height_m, apart=walls)
            # the per-frame stages after segmentation, as Pipeline.run has them
            segmentation, stairwells = _add_stairwells(segmentation, hole_mask, points_g)
            segments = compute_features(points_g, segmentation, pipe.thresholds)
            # the wall segments are those segment() made of the wall pixels (as Pipeline.run)
            apart = segmentation.apart_ids
            wall_ids = _wall_segments(segmentation, walls) if apart is None else set(apart)
            if pipe.merge:
                merged = merge_pieces(segmentation, segments, thresholds=pipe.thresholds,
                                      keep_apart=set(stairwells) | wall_ids)
                if merged is not None:
                    segmentation, segments = merged.segmentation, merged.segments
                    stairwells = {int(merged.new_id[k]): v for k, v in stairwells.items()}
                    wall_ids = {int(merged.new_id[k]) for k in wall_ids if merged.new_id[k] >= 0}
            lap("segment")
            obs = []
            for i, s in enumerate(segments):
                cw = world.to_world_xz(s.centroid_m[[0, 2]][None])[0]
                obs.append(Observation(i, np.array([cw[0], s.centroid_m[1], cw[1]]),
                                       world.to_world_xz(s.footprint_m), float(s.area_m2), float(s.height_m),
                                       float(s.min_y_m), int(s.height_class), int(s.area_class), int(s.n_points)))
            tracks = self.tracker.update(obs, t)
            lap("track")
            self._classify(pipe, tracks, segments, segmentation, stairwells, wall_ids, points_g)
            lap("classify")
            holes_xz = self._fuse_holes(points_g[hole_mask][:, [0, 2]] if hole_mask.any() else np.empty((0, 2)),
                                        world)
        objects, shown = self._scene_objects(tracks, world)
        if world is None:
            pins = blank_frame(self.device)
            placements = []
        else:
            pins, placements = synthesize_pins(objects, self.device, pipe.label_set, holes_xz, pipe.view)
        target = device_levels(pins, self.device)
        lap("synthesis")
        update, why = self._offer(target, pins, t, shown, objects, placements, world)
        lap("display")
        clock.total()
        record = {
            "frame": int(index),
            "t": round(float(t), 6),
            "pose": None if world is None else world.to_dict(),
            "objects": [self._track_dict(tr) for tr in tracks if tr.confirmed],
            "display": {"sent": update is not None, "why": why, **(update.to_dict() if update else {})},
            "warnings": warnings,
            "timing_ms": timing,
        }
        self._frame_i += 1
        return StreamFrameResult(record, target, pins, update, world, tracks, segmentation, segments, ground,
                                 depth_m, timing)

    # ------------------------------------------------------------------ stages
    def _classify(self, pipe: Pipeline, tracks: list[Track], segments, segmentation, stairwells,
                  walls: set[int] | None = None, points_g: np.ndarray | None = None) -> None:
        if pipe.classifier is None:
            for tr in tracks:
                if tr.seen_now and tr.evidence.n == 0:
                    tr.evidence.add(None, None)
            return
        fi = self._frame_i
        # undecided tracks keep collecting votes; decided ones (a label, or "none": walls, the
        # person) are re-checked every recheck_frames, so a wall does not take a classifier
        # slot every frame (it did: most of the classifier's time on the rendered walks);
        # fewest votes first (round robin)
        due = [tr for tr in tracks if tr.seen_now and tr.segment_index is not None
               and (tr.evidence.current is None or fi - tr.last_classified_frame >= self.p.recheck_frames)]
        due.sort(key=lambda tr: (tr.evidence.current is not None, tr.n_classified, tr.last_classified_frame))
        due = due[: self.p.max_classify]
        if not due:
            return
        grid = None if points_g is None else (points_g, segmentation.labels)
        preds = pipe._classify([segments[tr.segment_index] for tr in due], stairwells, walls, grid=grid)
        for tr, pr in zip(due, preds, strict=True):
            tr.evidence.add(None if pr.label is None else str(pr.label),
                            None if pr.prediction is None else float(pr.prediction.prob))
            tr.n_classified += 1
            tr.last_classified_frame = fi

    def _fuse_holes(self, holes_xz: np.ndarray, world: WorldPose) -> np.ndarray:
        """Hole cells of the world grid seen in ``hole_votes`` of the last 3 frames, as
        ground-frame [x, z] cell centres. Cells are one int64 key each (x and z cell index
        packed), so a frame's tens of thousands of hole points reduce with one 1-D unique."""
        cell = self.p.hole_cell_m
        if len(holes_xz):
            idx = np.floor(world.to_world_xz(holes_xz) / cell).astype(np.int64) + _CELL_OFFSET
            cells = np.unique(idx[:, 0] * _CELL_SPAN + idx[:, 1])
        else:
            cells = np.empty(0, dtype=np.int64)
        self._holes.append(cells)
        keys, counts = np.unique(np.concatenate(list(self._holes)), return_counts=True)
        keep = keys[counts >= min(self.p.hole_votes, len(self._holes))]
        if not keep.size:
            return np.empty((0, 2))
        ij = np.stack([keep // _CELL_SPAN, keep % _CELL_SPAN], axis=1) - _CELL_OFFSET
        return world.to_ground_xz((ij.astype(np.float64) + 0.5) * cell)

    def _scene_objects(self, tracks: list[Track], world: WorldPose | None) -> tuple[list[SceneObject], list[Track]]:
        if world is None:
            return [], []
        objs, shown = [], []
        for tr in tracks:
            if not tr.confirmed:
                continue
            fp = world.to_ground_xz(tr.shown_footprint_w)
            c = world.to_ground_xz(tr.shown_centroid_w[[0, 2]][None])[0]
            label = tr.evidence.label
            drop = bool(tr.min_y_m < -DROP_BELOW_M and tr.height_m < DROP_BELOW_M) or label == "stairs_down"
            if label == "stairs_up" and tr.centroid_w[1] < -DROP_BELOW_M:
                label = "stairs_down"
            objs.append(SceneObject(id=tr.id, semantic_class=None if label is None else SemanticClass(label),
                                    height_class=tr.height_class, area_class=tr.area_class, footprint_m=fp,
                                    centroid_m=np.array([c[0], tr.centroid_w[1], c[1]]), drop=drop))
            shown.append(tr)
        return objs, shown

    def _offer(self, target, pins, t, shown, objects, placements, world=None):
        rows_of: dict[int, tuple[int, int]] = {}
        urgent: list[str] = []
        urgent_rows: list[tuple[int, int]] = []
        for tr, obj in zip(shown, objects, strict=True):
            rc = self.mapper.to_pin(obj.footprint_m)
            r0 = int(np.clip(np.floor(rc[:, 0].min()), 0, self.device.rows - 1))
            r1 = int(np.clip(np.ceil(rc[:, 0].max()), 0, self.device.rows - 1))
            rows_of[tr.id] = (r0, r1)
            if tr.id in self._on_device:
                continue
            mask = np.zeros(self.corridor.shape, np.uint8)
            pts = np.rint(rc[:, ::-1]).astype(np.int32).reshape(-1, 1, 2)
            cv2.fillPoly(mask, [pts], 1)
            if (mask.astype(bool) & self.corridor).any():
                kind = "drop-off ahead" if obj.drop else "new obstacle in the corridor"
                urgent.append(f"{kind} (track {tr.id})")
                urgent_rows.append((r0, r1))
        # raised pins new in the corridor, whichever track they belong to (an obstacle the
        # association gave to an old track): what the device shows, moved by the walk since
        # it was sent, does not explain them
        if self._sent_raised_w is not None and world is not None:
            before = np.zeros(self.corridor.shape, np.uint8)
            if len(self._sent_raised_w):
                r, c, inside = self.mapper.pin_index(world.to_ground_xz(self._sent_raised_w))
                before[r[inside], c[inside]] = 1
                # two pins of slack: odometry error and footprint updates move edges by 1-2 pins
                before = cv2.dilate(before, np.ones((5, 5), np.uint8))
            fresh = self.corridor & (pins >= FOOTPRINT) & (before == 0)
            opened = cv2.morphologyEx(fresh.astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
            if int(opened.sum()) >= self.p.min_fresh_pins and not any("new obstacle" in u for u in urgent):
                rr = np.flatnonzero(fresh.any(axis=1))
                urgent.append("new obstacle in the corridor")
                urgent_rows.append((int(rr.min()), int(rr.max())))
        hole_c = (pins == HOLE) & self.corridor
        hole_rows = None
        binary = self.device.n_levels < 3
        # what the finger feels of the holes: lowered pins on a device that shows holes, the
        # texture dots (fit.hole_dots) on one that does not (n = 3 devices lose holes)
        felt = hole_c & (target == 1) if binary else hole_c
        need = 1 if binary else self.scheduler.p.min_hole_pins
        if int(hole_c.sum()) >= self.scheduler.p.min_hole_pins and int(felt.sum()) >= need \
                and (binary or self.device.n_levels >= 4):
            rr = np.flatnonzero(felt.any(axis=1))
            hole_rows = (int(rr.min()), int(rr.max()))
            sent = self.scheduler.sent
            shown_before = sent is not None and int(((sent == (1 if binary else HOLE)) & felt).sum()) >= need
            if not shown_before:
                urgent.append("drop-off ahead")
                urgent_rows.append(hole_rows)
        update, why = self.scheduler.offer(target, t, urgent, urgent_rows, rows_of, hole_rows)
        if update is not None:
            self._on_device = set(rows_of)
            if world is not None:
                self._sent_raised_w = world.to_world_xz(self.mapper.to_ground(np.argwhere(pins >= FOOTPRINT)))
        return update, why

    def _ground(self, depth_m: np.ndarray, cam: Camera, pipe: Pipeline):
        """This frame's floor: the last frame's plane refitted where that is safe
        (:func:`~semsynth.perception.ground.track_ground`), else the full detection."""
        key = self._cam_key(cam)
        ground = None
        every = int(self.p.full_ground_every)
        if self._floor is not None and self._floor[0] == key and 0 < every and self._since_search < every:
            ground = track_ground(depth_m, cam, self._floor[1], pipe.ground_params)
        if ground is None:
            # depth=: its faster passes over the contiguous depth image, the same result (as
            # Pipeline.run calls it; see detect_ground)
            ground = detect_ground(cam.backproject(depth_m), cam, method=pipe.ground_method,
                                   params=pipe.ground_params, depth=depth_m)
            self._since_search = 1
        else:
            self._since_search += 1
        self._floor = (key, ground.plane) if ground.found and ground.plane is not None else None
        return ground

    @staticmethod
    def _track_dict(tr: Track) -> dict:
        return {"track": tr.id, "label": tr.evidence.label, "prob": tr.evidence.prob,
                "centroid_m": [round(float(v), 4) for v in tr.centroid_w], "seen": tr.seen_now,
                "height_class": tr.height_class}


def ground_points(depth: np.ndarray, camera: Camera, pose) -> np.ndarray:
    """(H, W, 3) float32 ground-frame points straight from the depth (same as
    ``pose.to_ground(camera.backproject(depth))``, NaN where no reading).

    Each ground coordinate is depth x (R r) + offset with r = (u, v, 1) the pixel's ray, and
    R r is a row term plus a column term: two broadcast operations per channel instead of
    a (H*W) x 3 x 3 product (about 3 x faster here).
    """
    rot = pose.rotation().astype(np.float32)
    u = ((np.arange(camera.width, dtype=np.float32) - np.float32(camera.cx)) / np.float32(camera.fx))[None, :]
    v = ((np.arange(camera.height, dtype=np.float32) - np.float32(camera.cy)) / np.float32(camera.fy))[:, None]
    out = np.empty((camera.height, camera.width, 3), dtype=np.float32)
    for k in range(3):
        ray = rot[k, 0] * u + (rot[k, 1] * v + rot[k, 2])
        np.multiply(depth, ray, out=out[..., k])
    out[..., 1] += np.float32(pose.height_m)
    return out


# --------------------------------------------------------------------------- driving a source


def _depth_colour(depth: np.ndarray, height: int) -> np.ndarray:
    d = np.nan_to_num(depth, nan=0.0)
    img = cv2.applyColorMap(np.clip(d / 5.0 * 255, 0, 255).astype(np.uint8), cv2.COLORMAP_TURBO)
    img[d == 0] = 0
    img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    w = int(round(img.shape[1] * height / img.shape[0]))
    return cv2.resize(img, (w, height), interpolation=cv2.INTER_NEAREST)


class VideoOut:
    """Pin frames (what the finger feels at each frame's time) beside the depth: MP4, else animated PNG."""

    def __init__(self, folder: Path, fps: float):
        self.folder, self.fps = folder, max(1.0, float(fps))
        self._writer = None
        self._frames: list[np.ndarray] = []
        self.path: Path | None = None
        self._tmp: Path | None = None

    def add(self, depth: np.ndarray | None, levels: np.ndarray) -> None:
        from semsynth.io.render import pins_image

        pins = pins_image(levels, cell_px=5, legend=False)
        h = pins.shape[0]
        left = np.zeros((h, int(h * 4 / 3), 3), np.uint8) if depth is None else _depth_colour(depth, h)
        img = np.concatenate([left, pins], axis=1)
        img = img[: img.shape[0] // 2 * 2, : img.shape[1] // 2 * 2]
        if self._writer is None and not self._frames:
            self._tmp = self.folder / ".pins_video.mp4.tmp.mp4"
            wr = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps,
                                 (img.shape[1], img.shape[0]))
            if wr.isOpened():
                self._writer = wr
            else:  # pragma: no cover - no MP4 codec: fall back to an animated PNG
                self._tmp = None
        if self._writer is not None:
            self._writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        else:  # pragma: no cover
            self._frames.append(cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2)))

    def close(self) -> Path | None:
        if self._writer is not None:
            self._writer.release()
            self.path = self.folder / "pins_video.mp4"
            os.replace(self._tmp, self.path)
        elif self._frames:  # pragma: no cover
            from PIL import Image

            from semsynth.io.fileio import atomic_write

            imgs = [Image.fromarray(f) for f in self._frames]
            self.path = self.folder / "pins_video.png"
            atomic_write(self.path, lambda fh: imgs[0].save(fh, format="PNG", save_all=True,
                                                            append_images=imgs[1:],
                                                            duration=int(1000 / self.fps)))
        return self.path

    def abort(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        if self._tmp is not None and self._tmp.exists():
            self._tmp.unlink()


def run_stream(source: Source, out: str | Path, camera: str | Path | Camera | None = None, device: str = "basisr",
               labels: str = "zatout2021", every: int = 1, progress: bool = True, video: bool = True,
               classifier: Any = "default", **pipeline_kwargs: Any) -> dict[str, Any]:
    """Run a source through the stream pipeline; write DIR/frames.jsonl, the final scene and the video."""
    from tqdm import tqdm

    from semsynth.io.fileio import ensure_dir, json_default, write_json
    from semsynth.io.outputs import write_outputs

    if int(every) < 1:
        raise InputError(f"--every must be >= 1, got {every}")
    out = ensure_dir(out)
    cam = camera if camera is not None else (source.camera or "kinect1")
    proc = StreamProcessor(camera=cam, device=device, labels=labels, classifier=classifier, **pipeline_kwargs)
    bad: list[dict] = []
    last: StreamFrameResult | None = None
    n_done = 0
    t_last = 0.0
    times = []
    vid = VideoOut(out, 30.0) if video else None
    lines = out / "frames.jsonl"
    total = len(source) or None
    user_camera = camera is not None
    try:
        with open(lines, "w", encoding="utf-8") as fh, tqdm(total=total, desc="stream", unit="frame",
                                                            disable=not progress, file=sys.stderr) as bar:
            fps_est = None
            for frame in source:
                bar.update(1)
                if frame.index % every:
                    continue
                if frame.error is not None or frame.depth is None:
                    bad.append({"frame": frame.index, "error": frame.error})
                    fh.write(json.dumps({"frame": frame.index, "t": round(frame.t, 6), "error": frame.error}) + "\n")
                    fh.flush()
                    continue
                if vid is not None and fps_est is None and frame.t > 0:
                    fps_est = frame.index / frame.t
                    vid.fps = max(1.0, min(60.0, fps_est / every))
                frame_cam = None if user_camera else frame.camera
                try:
                    tic = time.perf_counter()
                    res = proc.process(frame.depth, frame.t, frame.index, frame_cam, frame.name, trusted=True)
                    times.append(time.perf_counter() - tic)
                except InputError as exc:  # a frame that does not fit the camera: skip it, say so
                    bad.append({"frame": frame.index, "error": str(exc)})
                    fh.write(json.dumps({"frame": frame.index, "t": round(frame.t, 6), "error": str(exc)}) + "\n")
                    fh.flush()
                    continue
                fh.write(json.dumps(res.record, default=json_default) + "\n")
                fh.flush()
                if vid is not None:
                    vid.add(res.depth, proc.scheduler.display.state(frame.t).levels)
                last, n_done, t_last = res, n_done + 1, frame.t
    except BaseException:
        if vid is not None:
            vid.abort()
        raise
    video_path = vid.close() if vid is not None else None
    if last is None:
        raise InputError("no frame of the stream could be used" + (f" ({bad[0]['error']})" if bad else ""),
                         getattr(source, "path", getattr(source, "folder", None)))
    for b in bad:
        print(f"semsynth stream: warning: frame {b['frame']} skipped: {b['error']}", file=sys.stderr)
    summary = {
        "source": source.describe(),
        "frames": n_done,
        "skipped": bad,
        "duration_s": round(t_last, 4),
        "fps_processing": round(n_done / sum(times), 2) if times else None,
        "display": proc.scheduler.stats(max(t_last, 1e-9)),
        "tracks": [StreamProcessor._track_dict(tr) for tr in last.tracks if tr.confirmed],
        "outputs": {"frames.jsonl": str(lines), "video": None if video_path is None else str(video_path)},
    }
    scene = _final_scene(proc, last, summary)
    result = SynthesisResult(pins=last.source_pins, scene=scene, depth=last.depth, ground=last.ground,
                             segmentation=last.segmentation, segments=last.segments)
    files = write_outputs(result, out)
    summary["outputs"].update(files)
    ups = proc.scheduler.updates
    summary["outputs"]["display_updates.npz"] = str(write_npz(
        out / "display_updates.npz", t=np.array([u.t for u in ups]), done_at=np.array([u.end for u in ups]),
        frames=np.stack([u.frame for u in ups]).astype(np.int8)))
    write_json(out / "stream.json", summary)
    summary["outputs"]["stream.json"] = str(out / "stream.json")
    return summary


def write_npz(path: Path, **arrays: np.ndarray) -> Path:
    """Arrays into one .npz, written atomically (the redraws a study or the env can replay)."""
    import io

    from semsynth.io.fileio import write_bytes

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return write_bytes(path, buf.getvalue())


def _final_scene(proc: StreamProcessor, last: StreamFrameResult, summary: dict) -> dict:
    """The last frame's scene (as ``synthesize`` writes it) with the tracks' fused labels."""
    by_seg = {tr.segment_index: tr for tr in last.tracks if tr.seen_now and tr.segment_index is not None}
    labels = []
    for i, _ in enumerate(last.segments):
        tr = by_seg.get(i)
        lab = None if tr is None else tr.evidence.label
        labels.append(SegmentLabel(prediction=None, label=None if lab is None else SemanticClass(lab)))
    pipe = proc.pipe
    warnings = list(last.record["warnings"])
    ground = last.ground
    if ground is None:  # pragma: no cover - a processed frame always has one
        raise InputError("no ground result for the final frame")
    scene = pipe._scene_dict(str(last.record["frame"]), ground, last.segments, labels, [], warnings,
                             last.timing_ms)
    scene["stream"] = {"frames": summary["frames"], "tracks": summary["tracks"], "pose": last.record["pose"]}
    if math.isfinite(last.record["t"]):
        scene["stream"]["t"] = last.record["t"]
    return scene

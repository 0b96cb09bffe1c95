"""Procedural indoor scenes in the ground frame and their rendering with exact ground truth.

A scene is a floor (possibly with a pit cut into it) plus objects (walls, furniture, stairs),
all as meshes in the ground frame (origin on the floor below the camera, x right, y up,
z forward). :func:`render` ray-casts one frame through a :class:`~semsynth.perception.camera.Camera` at
a :class:`~semsynth.perception.camera.Pose` and reads every ground-truth mask off the same rays as the
depth, so truth and depth can never disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from semsynth.classes import SEMANTIC_OF, FineClass, SemanticClass
from semsynth.perception.camera import Camera, Pose
from semsynth.sim import primitives as prim
from semsynth.sim.noise import SENSORS, KinectNoise, SensorModel, apply_range, quantize, sensor_noise
from semsynth.sim.raycast import CompiledMeshes, cast

SCENE_KINDS = ("room", "furniture", "stairs_up", "stairs_down", "hole", "empty", "no_ground")
# "rooms_train" / "rooms_val": the furniture-style splits of semsynth.sim.rooms
# (shapes.split_styles: the training styles less about a fifth kept for validation), for data
# fitted on the training styles and checked on styles it never saw, held_out still untouched
STYLE_SPLITS = ("all", "train", "held_out", "rooms_train", "rooms_val")

# The camera the demo renders from: a Kinect v1 on a chest / head mount at 1.2 m, pitched
# 15 deg down (the brief for `semsynth demo`; the paper's user wears the sensor at chest height).
DEMO_POSE = Pose(height_m=1.2, pitch_deg=15.0, roll_deg=0.0)

# Horizontal half field of view used to keep objects in view: the kinect1 preset's
# 2 atan(320 / 582.6) = 57.6 deg, i.e. tan(28.8 deg) = 0.55; 0.45 leaves a margin for yaw.
_VIEW_SLOPE = 0.45
# Wall height 2.5 m and thickness 0.1 m: common residential values (Neufert, Architects' Data).
_WALL_H_M, _WALL_T_M = 2.5, 0.1
# Stair geometry: riser 0.15-0.19 m and tread 0.25-0.32 m span residential and public
# building codes (IRC R311.7.5: riser <= 196 mm, tread >= 254 mm; IBC 1011.5: 102-178 mm, >= 279 mm).
_RISE_M, _TREAD_M = (0.15, 0.19), (0.25, 0.32)


@dataclass
class PlacedMesh:
    """One thing in a simulated room: a closed mesh placed in the ground frame plus what it is
    (the ray caster's input; what a frame shows of it is its :class:`ObjectTruth`).

    ``kind``: "box", "cylinder", "wall", "stairs_up", "stairs_down" or a fine furniture class
    ("chair", ...). ``fine_label``: the fine class (ModelNet40 name) when the object stands
    for one, else None. ``semantic``: the semantic class derived from it (stairs either way
    are "stairs", the network's class; ``kind`` says up or down). ``style``: the
    ``semsynth.learning.shapes`` style of a procedural piece ("four_legs/solid/none"), else None.
    """

    mesh: trimesh.Trimesh
    kind: str
    fine_label: FineClass | None = None
    semantic: SemanticClass | None = None
    style: str | None = None

    def __post_init__(self) -> None:
        if self.fine_label is not None:
            self.fine_label = FineClass(self.fine_label)
            if self.semantic is None:
                self.semantic = SEMANTIC_OF[self.fine_label]


@dataclass
class SceneSpec:
    """A procedural scene: objects (index k = instance id k) and the floor structure.

    ``floor`` holds the floor pieces at y = 0 and any surfaces below it (pit walls and
    bottom); they carry instance id -1. ``seed`` and ``kind`` record how it was made;
    ``pose`` is a camera pose that sees it well (renders may use any other).
    """

    objects: list[PlacedMesh]
    floor: list[trimesh.Trimesh]
    kind: str = "custom"
    seed: int | None = None
    pose: Pose | None = None  # a camera pose that sees the scene well (the demo's is DEMO_POSE)
    _compiled: CompiledMeshes | None = field(default=None, init=False, repr=False, compare=False)
    _static: list | None = field(default=None, init=False, repr=False, compare=False)

    def __getstate__(self) -> dict:
        """Pickle without the Embree scene (not picklable; rebuilt on first use)."""
        state = self.__dict__.copy()
        state["_compiled"] = None
        return state

    def compiled(self) -> CompiledMeshes:
        """All meshes in one Embree scene, built on first use and kept (the scene is not edited after)."""
        if self._compiled is None:
            parts = [o.mesh for o in self.objects] + list(self.floor)
            self._compiled = CompiledMeshes.build(parts)
        return self._compiled

    def object_geometry(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per object (bounding-box min, max, footprint hull), computed once per scene."""
        if self._static is None:
            self._static = []
            for obj in self.objects:
                vtx = np.asarray(obj.mesh.vertices)
                self._static.append((vtx.min(axis=0), vtx.max(axis=0), _footprint(obj.mesh)))
        return self._static

    def is_ground_part(self) -> np.ndarray:
        """(n_objects + n_floor,) bool: which parts are floor pieces lying on y = 0."""
        flags = [False] * len(self.objects)
        flags += [bool(np.all(np.abs(m.vertices[:, 1]) < 1e-9)) for m in self.floor]
        return np.array(flags, dtype=bool)


@dataclass
class ObjectTruth:
    """Ground truth of one scene object, seen from one view.

    Whole-object values (from the mesh): ``height_m`` (top, max y), ``min_y_m`` (bottom;
    negative for stairs going down), ``footprint_m`` (M, 2) [x, z] convex hull of the mesh
    on the floor, ``centroid_m`` (3,) centre of the mesh's bounding box. Per-view values:
    ``n_pixels`` (pixels whose ray hits it), ``n_valid`` (of those, pixels with a depth
    reading), ``visible_height_m`` (90th percentile of the hit points' y, as the pipeline
    measures height; NaN if unseen) and ``visible_centroid_m`` (mean hit point; NaN if unseen).
    """

    index: int
    kind: str
    height_m: float
    footprint_m: np.ndarray
    centroid_m: np.ndarray
    n_pixels: int
    n_valid: int = 0
    min_y_m: float = 0.0
    visible_height_m: float = math.nan
    visible_centroid_m: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    fine_label: FineClass | None = None
    semantic: SemanticClass | None = None
    style: str | None = None


@dataclass
class RenderedFrame:
    """One rendered depth frame and its exact ground truth (all (H, W) arrays share the rays).

    ``depth``: float32 metres, NaN = no reading (sensor model applied when noise is on).
    ``depth_exact``: float32 noise-free planar depth of every hit, NaN = the ray hit nothing
    (no range limit). ``ground_mask``: the ray hits the floor plane y = 0. ``hole_mask``: the
    ray hits the floor structure or stairs going down below y = 0 (pit walls and bottom,
    lower floor, treads). ``instance``:
    int32, k = ``scene.objects[k]``, -1 = floor structure or nothing. The masks describe the
    geometry: a pixel keeps its truth even when the sensor dropped its reading (see ``valid``).
    """

    depth: np.ndarray
    depth_exact: np.ndarray
    ground_mask: np.ndarray
    hole_mask: np.ndarray
    instance: np.ndarray
    objects: list[ObjectTruth]
    pose: Pose
    camera: Camera

    @property
    def valid(self) -> np.ndarray:
        """(H, W) bool: pixels with a depth reading."""
        return np.isfinite(self.depth)

    @property
    def points_ground(self) -> np.ndarray:
        """(H, W, 3) float32 exact hit points in the ground frame (NaN = no hit), from ``depth_exact``."""
        return self.pose.to_ground(self.camera.backproject(self.depth_exact))


# --------------------------------------------------------------------------- building scenes


def _footprint(mesh: trimesh.Trimesh) -> np.ndarray:
    xz = np.asarray(mesh.vertices)[:, [0, 2]]
    try:
        hull = ConvexHull(xz)
    except QhullError:  # degenerate mesh (its vertices on a line in x, z): its bounding rectangle
        lo, hi = xz.min(axis=0), xz.max(axis=0)
        return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    return xz[hull.vertices]


def _room(rng: np.random.Generator, min_back_m: float = 0.0,
          x_span: tuple[float, float] | None = None) -> tuple[list[PlacedMesh], tuple]:
    """Walls of a rectangular room around the camera; returns them and the floor extent.

    ``min_back_m``: the back wall stands at least this far ahead (so a pit fits in front of it);
    ``x_span``: the side walls stand outside this x range (so a wide staircase fits).
    """
    # room 3.5-6 m wide and its back wall 4.2-6 m ahead: ordinary living-room sizes; some
    # scenes put the back wall beyond the Kinect's 4.5 m range on purpose
    width = rng.uniform(3.5, 6.0)
    x_left = -rng.uniform(0.35, 0.65) * width
    x_right = x_left + width
    z_back = max(rng.uniform(4.2, 6.0), min_back_m)
    if x_span is not None:
        x_left, x_right = min(x_left, x_span[0] - 0.1), max(x_right, x_span[1] + 0.1)
    z_front = -1.0
    walls = [
        prim.box_between((x_left - _WALL_T_M, 0.0, z_front), (x_left, _WALL_H_M, z_back + _WALL_T_M)),
        prim.box_between((x_right, 0.0, z_front), (x_right + _WALL_T_M, _WALL_H_M, z_back + _WALL_T_M)),
    ]
    walls.append(prim.box_between((x_left, 0.0, z_back), (x_right, _WALL_H_M, z_back + _WALL_T_M)))
    objs = [PlacedMesh(w, "wall") for w in walls]
    return objs, (x_left, x_right, z_front, z_back)


# Furniture-size boxes (width, height, depth ranges, m) standing in for classes until the
# procedural furniture of semsynth.learning.shapes is placed; ranges from Neufert, Architects' Data
# (dining table 0.72-0.76 m high, chair seat 0.40-0.48 m, dresser 0.8-1.2 m, bed 0.4-0.6 m).
_BOX_TYPES: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "table": ((0.8, 1.6), (0.70, 0.78), (0.6, 0.9)),
    "night_stand": ((0.4, 0.55), (0.45, 0.65), (0.35, 0.5)),
    "dresser": ((0.8, 1.4), (0.8, 1.2), (0.4, 0.6)),
    "bed": ((0.9, 1.6), (0.4, 0.6), (1.9, 2.1)),
    "bench": ((1.0, 1.6), (0.40, 0.48), (0.3, 0.45)),
    "wardrobe": ((0.8, 1.2), (1.6, 2.0), (0.5, 0.6)),
}
# Upright cylinders: radius, height (m): stools, bins, round side tables, pedestals (assumed).
_CYL_RADIUS_M, _CYL_HEIGHT_M = (0.15, 0.4), (0.3, 1.0)


class _Placer:
    """Keeps objects apart by bounding circles on the floor and inside the camera's view."""

    def __init__(self, rng: np.random.Generator, extent: tuple, margin_m: float = 0.25):
        self.rng = rng
        self.extent = extent
        self.margin = margin_m
        self.taken: list[tuple[float, float, float]] = []

    def reserve(self, x: float, z: float, r: float) -> None:
        self.taken.append((x, z, r))

    def find(self, radius: float, z_range: tuple[float, float] = (1.3, 3.7), tries: int = 60):
        """A free spot (x, z) for a footprint of ``radius``, or None after ``tries`` draws.

        Centres 1.3-3.7 m ahead keep objects inside the paper's 0.8-4.0 m pass-through window
        and past the floor's first visible row for a camera at 1.2 m pitched 15 deg (1.57 m).
        """
        x0, x1, _, z_back = self.extent
        for _ in range(tries):
            z = self.rng.uniform(*z_range)
            half = max(0.0, _VIEW_SLOPE * z - radius)
            x = self.rng.uniform(-half, half)
            if x - radius < x0 + self.margin or x + radius > x1 - self.margin or z + radius > z_back - 0.1:
                continue
            if all(math.hypot(x - a, z - b) > radius + r + self.margin for a, b, r in self.taken):
                self.reserve(x, z, radius)
                return x, z
        return None


def _random_furniture(rng: np.random.Generator, placer: _Placer) -> PlacedMesh | None:
    """One box or cylinder of furniture size, placed free of the others (None if no room)."""
    if rng.random() < 0.3:
        r = rng.uniform(*_CYL_RADIUS_M)
        h = rng.uniform(*_CYL_HEIGHT_M)
        spot = placer.find(r)
        if spot is None:
            return None
        return PlacedMesh(prim.cylinder(r, h, spot[0], spot[1]), "cylinder")
    name = list(_BOX_TYPES)[rng.integers(len(_BOX_TYPES))]
    (w0, w1), (h0, h1), (d0, d1) = _BOX_TYPES[name]
    size = (rng.uniform(w0, w1), rng.uniform(h0, h1), rng.uniform(d0, d1))
    radius = 0.5 * math.hypot(size[0], size[2])
    spot = placer.find(radius)
    if spot is None:
        return None
    yaw = rng.uniform(-math.pi / 4, math.pi / 4)
    return PlacedMesh(prim.box(size, spot[0], spot[1], yaw), "box", fine_label=None)


def _pick_style(fine: str, split: str, rng: np.random.Generator) -> str:
    from semsynth.learning import shapes

    pool = {"all": shapes.styles, "train": shapes.train_styles, "held_out": lambda c: list(shapes.HELD_OUT[c]),
            "rooms_train": lambda c: shapes.split_styles(c, "train"),
            "rooms_val": lambda c: shapes.split_styles(c, "val")}
    options = pool[split](fine)
    # wall-hung pieces (toilets) need a wall behind them; free-standing placement would float
    # them mid-room, so scenes leave those styles to the classifier's own data
    free = [o for o in options if "wall" not in o.split("/")]
    options = free or options
    return str(options[int(rng.integers(len(options)))])


def _procedural_piece(rng: np.random.Generator, placer: _Placer, classes: tuple[str, ...],
                      split: str) -> PlacedMesh | None:
    """One piece of ``semsynth.learning.shapes`` furniture at a random yaw, placed free of the others
    (None when it finds no room in the view)."""
    from semsynth.learning import shapes

    fine = classes[int(rng.integers(len(classes)))]
    style = _pick_style(fine, split, rng)
    mesh = shapes.generate(fine, rng, style)
    yaw = rng.uniform(-math.pi, math.pi)  # any orientation: rooms face furniture every way
    v = np.asarray(mesh.vertices)
    radius = float(np.max(np.hypot(v[:, 0], v[:, 2])))  # centred at x = z = 0 by contract
    spot = placer.find(radius)
    if spot is None:
        return None
    return PlacedMesh(prim.place(mesh, spot[0], spot[1], yaw), fine, fine_label=fine, style=style)


def _procedural_stairs(rng: np.random.Generator, split: str, x: float, z0: float) -> PlacedMesh:
    """A ``semsynth.learning.shapes`` staircase rising away from the camera, its near edge at ``z0``."""
    from semsynth.learning import shapes

    style = _pick_style("stairs", split, rng)
    mesh = shapes.generate("stairs", rng, style)
    lo, hi = mesh.bounds
    mesh.apply_translation((x - (lo[0] + hi[0]) / 2.0, 0.0, z0 - lo[2]))
    return PlacedMesh(mesh, "stairs_up", fine_label="stairs", style=style)


def _stairs_params(rng: np.random.Generator, n_range: tuple[int, int]) -> tuple[int, float, float, float]:
    n = int(rng.integers(n_range[0], n_range[1] + 1))
    # flight width 0.8-1.4 m: residential minimum 0.9 m (IRC R311.7.1) to a wide public flight
    return n, rng.uniform(*_RISE_M), rng.uniform(*_TREAD_M), rng.uniform(0.8, 1.4)


def make_scene(seed: int, kind: str = "room", furniture: bool = False, n_objects: int | None = None,
               classes: tuple[str, ...] | None = None, styles: str = "all") -> SceneSpec:
    """A procedural indoor scene of the given ``kind``, the same for the same seed.

    * "room": floor, walls, 2-5 furniture-size boxes and cylinders (``n_objects`` to fix it);
    * "furniture": a room with 2-5 pieces of procedural furniture (= "room" with furniture=True;
      when a big piece such as a bed fills the view, fewer fit: 1-5 then);
    * "stairs_up": a room with a flight going up ahead, plus 0-2 objects;
    * "stairs_down": a room with a stairwell ahead (a pit with steps going down), plus 0-2
      objects; the treads fall away about as fast as the rays, so a camera sees them when
      pitched down 25 degrees or more (``scene.pose`` is such a pose);
    * "hole": a room with a rectangular drop 0.3-1.2 m deep ahead, plus 0-2 objects;
    * "empty": a floor only;
    * "no_ground": a wall filling the view 0.9-1.3 m ahead and no floor at all.

    ``furniture``: the objects (and the flight of "stairs_up") are ``semsynth.learning.shapes``
    furniture of the fine ``classes`` (default: all but stairs) in ``styles`` "all", "train"
    or "held_out" (the classifier's split) or "rooms_train" / "rooms_val" (the training styles
    split as :func:`semsynth.learning.shapes.split_styles` splits them), with fine_label,
    semantic class and style set;
    otherwise boxes and cylinders of furniture size.
    """
    if kind not in SCENE_KINDS:
        raise ValueError(f"unknown scene kind {kind!r} (known: {', '.join(SCENE_KINDS)})")
    if styles not in STYLE_SPLITS:
        raise ValueError(f"unknown style split {styles!r} (known: {', '.join(STYLE_SPLITS)})")
    recorded_kind = kind
    if kind == "furniture":
        kind, furniture = "room", True
    if furniture:
        from semsynth.learning import shapes

        pool = tuple(classes) if classes else tuple(c for c in shapes.FINE_CLASSES if c != "stairs")
        unknown = [c for c in pool if c not in shapes.FINE_CLASSES]
        if unknown:
            raise ValueError(f"unknown furniture classes {unknown} (known: {', '.join(shapes.FINE_CLASSES)})")
    rng = np.random.default_rng(seed)
    pose = Pose(1.2, 30.0 if kind == "stairs_down" else DEMO_POSE.pitch_deg, 0.0)
    big = (-10.0, 10.0, -2.0, 12.0)
    if kind == "empty":
        return SceneSpec(objects=[], floor=prim.floor_with_hole(big, None), kind=kind, seed=seed, pose=pose)
    if kind == "no_ground":
        z = rng.uniform(0.9, 1.3)
        wall = prim.box_between((-20.0, -20.0, z), (20.0, 20.0, z + _WALL_T_M))
        return SceneSpec(objects=[PlacedMesh(wall, "wall")], floor=[], kind=kind, seed=seed, pose=pose)

    hole = None
    below: list[trimesh.Trimesh] = []
    extra: list[PlacedMesh] = []
    reserved: list[tuple[float, float, float]] = []
    min_back = 0.0
    x_span = None
    if kind == "stairs_up" and furniture:
        z0 = rng.uniform(1.6, 2.6)
        stairs = _procedural_stairs(rng, styles, rng.uniform(-0.3, 0.3), z0)
        extra.append(stairs)
        lo, hi = stairs.mesh.bounds
        centre = (lo + hi) / 2.0
        reserved.append((centre[0], centre[2], 0.5 * math.hypot(hi[0] - lo[0], hi[2] - lo[2])))
        min_back, x_span = hi[2] + 0.2, (lo[0], hi[0])
    elif kind == "stairs_up":
        n, rise, tread, width = _stairs_params(rng, (3, 8))
        z0 = rng.uniform(1.6, 2.6)
        x = rng.uniform(-0.3, 0.3)
        mesh = prim.stairs_up(n, rise, tread, width, x, z0)
        extra.append(PlacedMesh(mesh, "stairs_up", fine_label="stairs"))
        reserved.append((x, z0 + n * tread / 2, 0.5 * math.hypot(width, n * tread)))
        min_back = z0 + n * tread + 0.2
    elif kind in ("stairs_down", "hole"):
        if kind == "stairs_down":
            n, rise, tread, width = _stairs_params(rng, (4, 10))
            depth = n * rise
            length = n * tread + rng.uniform(0.3, 1.0)  # a landing at the bottom
            # the edge 1.0-1.8 m ahead: from farther the treads hide behind it (they fall
            # away about as fast as the camera's rays do)
            z0 = rng.uniform(1.0, 1.8)
        else:
            # drop 0.3-1.2 m: from a sunken floor to a loading dock or a basement opening (assumed)
            depth = rng.uniform(0.3, 1.2)
            width = rng.uniform(0.8, 2.0)
            length = rng.uniform(0.8, 2.0)
            z0 = rng.uniform(1.4, 2.4)
        x = rng.uniform(-0.3, 0.3)
        hole = (x - width / 2, x + width / 2, z0, z0 + length)
        below = prim.pit(hole, depth)
        if kind == "stairs_down":
            mesh = prim.stairs_down(n, rise, tread, width, x, z0)
            extra.append(PlacedMesh(mesh, "stairs_down", fine_label="stairs"))
        reserved.append((x, z0 + length / 2, 0.5 * math.hypot(width, length)))
        min_back = z0 + length + 0.3
    objects, extent = _room(rng, min_back, x_span)
    objects += extra
    placer = _Placer(rng, extent)
    for spot in reserved:
        placer.reserve(*spot)
    if kind == "room":
        count = int(rng.integers(2, 6)) if n_objects is None else int(n_objects)
    else:
        count = int(rng.integers(0, 3)) if n_objects is None else int(n_objects)
    if furniture:
        placed = 0
        for _ in range(10 * count):  # big pieces (beds, L sofas) often find no room: draw again
            if placed == count:
                break
            obj = _procedural_piece(rng, placer, pool, styles)
            if obj is not None:
                objects.append(obj)
                placed += 1
    else:
        for _ in range(count):
            obj = _random_furniture(rng, placer)
            if obj is not None:
                objects.append(obj)
    floor = prim.floor_with_hole(extent, hole) + below
    return SceneSpec(objects=objects, floor=floor, kind=recorded_kind, seed=seed, pose=pose)


# --------------------------------------------------------------------------- the demo scene


def _chair_like(x: float, z: float, yaw: float) -> trimesh.Trimesh:
    """Four legs, a seat at 0.45 m and a back to 0.9 m (Neufert: seat 0.40-0.48 m, back top 0.8-0.9 m)."""
    seat, leg, back = 0.45, 0.04, 0.04
    parts = [prim.box_between((-0.22, 0.42, -0.22), (0.22, seat, 0.22))]
    for sx in (-1, 1):
        for sz in (-1, 1):
            cx, cz = sx * (0.22 - leg / 2), sz * (0.22 - leg / 2)
            parts.append(prim.box_between((cx - leg / 2, 0.0, cz - leg / 2), (cx + leg / 2, 0.42, cz + leg / 2)))
    parts.append(prim.box_between((-0.22, seat, 0.22 - back), (0.22, 0.90, 0.22)))
    return prim.place(trimesh.util.concatenate(parts), x, z, yaw)


def _table_like(x: float, z: float, yaw: float, size=(1.0, 0.74, 0.6)) -> trimesh.Trimesh:
    """A 4 cm top on four 5 cm legs (dining table height 0.74 m, Neufert)."""
    w, h, d = size
    top, leg = 0.04, 0.05
    parts = [prim.box_between((-w / 2, h - top, -d / 2), (w / 2, h, d / 2))]
    for sx in (-1, 1):
        for sz in (-1, 1):
            cx, cz = sx * (w / 2 - 0.05), sz * (d / 2 - 0.05)
            parts.append(prim.box_between((cx - leg / 2, 0.0, cz - leg / 2), (cx + leg / 2, h - top, cz + leg / 2)))
    return prim.place(trimesh.util.concatenate(parts), x, z, yaw)


def _fitting_piece(fine: str, style: str, min_extent: tuple[float, float, float],
                   max_extent: tuple[float, float, float], seed: int) -> trimesh.Trimesh:
    """The first ``semsynth.learning.shapes`` piece (seeds seed, seed + 1, ...) whose bounding box lies
    between ``min_extent`` and ``max_extent`` (x, y, z), so the demo's layout holds whatever
    ranges the generator draws."""
    from semsynth.learning import shapes

    low, high = np.asarray(min_extent), np.asarray(max_extent)
    for k in range(500):
        mesh = shapes.generate(fine, np.random.default_rng(seed + k), style)
        if np.all(mesh.extents <= high) and np.all(mesh.extents >= low):
            return mesh
    raise RuntimeError(f"no {fine} of style {style} fits {min_extent}-{max_extent}")  # pragma: no cover


# Where the demo's pieces stand: (x, z, yaw) of the centre, and (x, z) of the flight's near
# edge. Chosen so that each is seen whole by DEMO_POSE, none hides another for more than a
# sliver, and everything stays short of 4.0 m (the paper's far limit).
_DEMO_AT: dict[str, tuple[float, ...]] = {
    "chair": (-0.6, 1.9, math.radians(200)),
    "table": (0.0, 2.65, math.radians(-8)),
    "dresser": (-1.25, 3.55, math.radians(165)),
    "stairs": (1.05, 2.5),
}


def demo_scene(furniture: bool = True) -> SceneSpec:
    """The fixed scene of `semsynth demo`: a chair, a table, a dresser and a flight of stairs up.

    Everything lies 1.5-4.0 m ahead, inside both the paper's 0.8-4.0 m view field and the
    image of a kinect1 camera at :data:`DEMO_POSE` (``scene.pose``); a wall on the left and
    one behind. ``furniture``: ``semsynth.learning.shapes`` pieces of fixed styles and seeds (styles
    the classifier trains on); False gives the same layout built from boxes.
    """
    if furniture:
        chair = prim.place(_fitting_piece("chair", "four_legs/solid/none", (0.4, 0.8, 0.4), (0.6, 1.0, 0.6), 1),
                           *_DEMO_AT["chair"])
        table = prim.place(_fitting_piece("table", "rect/legs4", (0.8, 0.7, 0.6), (1.0, 0.8, 0.75), 2),
                           *_DEMO_AT["table"])
        dresser = prim.place(_fitting_piece("dresser", "drawers/plinth/plain", (0.8, 0.8, 0.4), (1.2, 1.1, 0.6),
                                            3), *_DEMO_AT["dresser"])
        # no rail: its thin posts would come out as segments of their own
        flight = _fitting_piece("stairs", "straight/closed/none", (0.7, 0.5, 0.8), (0.8, 1.0, 1.1), 4)
        lo, hi = flight.bounds
        flight.apply_translation((_DEMO_AT["stairs"][0] - (lo[0] + hi[0]) / 2.0, 0.0, _DEMO_AT["stairs"][1] - lo[2]))
        styles = ["four_legs/solid/none", "rect/legs4", "drawers/plinth/plain", "straight/closed/none"]
        kinds = ["chair", "table", "dresser", "stairs_up"]
    else:
        chair = _chair_like(*_DEMO_AT["chair"])
        table = _table_like(*_DEMO_AT["table"])
        dresser = prim.box((1.0, 0.9, 0.45), *_DEMO_AT["dresser"])
        flight = prim.stairs_up(3, 0.17, 0.30, 0.8, *_DEMO_AT["stairs"], 0.0)
        styles = [None] * 4
        kinds = ["box", "box", "box", "stairs_up"]
    fines = ["chair", "table", "dresser", "stairs"]
    objects = [PlacedMesh(m, k, fine_label=f, style=st)
               for m, k, f, st in zip([chair, table, dresser, flight], kinds, fines, styles, strict=True)]
    objects += [
        PlacedMesh(prim.box_between((-2.1, 0.0, -1.0), (-2.0, _WALL_H_M, 4.4)), "wall"),
        PlacedMesh(prim.box_between((-2.1, 0.0, 4.3), (2.5, _WALL_H_M, 4.4)), "wall"),
    ]
    floor = prim.floor_with_hole((-2.0, 2.5, -1.0, 4.3), None)
    return SceneSpec(objects=objects, floor=floor, kind="demo", seed=None, pose=DEMO_POSE)


# --------------------------------------------------------------------------- rendering


def _object_truth(scene: SceneSpec, hits, camera: Camera, pose: Pose, instance: np.ndarray,
                  valid: np.ndarray) -> list[ObjectTruth]:
    """Per-object truth; the visible values come from the object's own hit pixels."""
    n_obj = len(scene.objects)
    flat = instance.ravel()
    sel = np.flatnonzero(flat >= 0)
    labels = flat[sel]
    counts = np.bincount(labels, minlength=n_obj)
    n_valid = np.bincount(labels, weights=valid.ravel()[sel], minlength=n_obj)
    # group the object pixels by instance (a stable radix sort on int16 labels)
    order = sel[np.argsort(labels.astype(np.int16 if n_obj < 32000 else np.int32), kind="stable")]
    starts = np.concatenate([[0], np.cumsum(counts)])
    out = []
    rot = pose.rotation()
    depth_flat = hits.depth.ravel()
    for k, (obj, (lo, hi, hull)) in enumerate(zip(scene.objects, scene.object_geometry(), strict=True)):
        n = int(counts[k])
        vis_h, vis_c = math.nan, np.full(3, np.nan)
        if n:
            idx = order[starts[k]: starts[k + 1]]
            ii, jj = np.divmod(idx, camera.width)
            t = depth_flat[idx].astype(np.float64)
            uu, vv = (jj - camera.cx) / camera.fx, (ii - camera.cy) / camera.fy
            # ground-frame coordinate a = (R (u t, v t, t))_a; mean of each, 90th percentile of y
            y = pose.height_m + t * (rot[1, 0] * uu + rot[1, 1] * vv + rot[1, 2])
            vis_h = float(np.percentile(y, 90))
            tu, tv, tt = (t * uu).mean(), (t * vv).mean(), t.mean()
            vis_c = rot @ np.array([tu, tv, tt]) + np.array([0.0, pose.height_m, 0.0])
        out.append(ObjectTruth(
            index=k, kind=obj.kind, height_m=float(hi[1]), footprint_m=hull.copy(),
            centroid_m=(lo + hi) / 2.0, n_pixels=n, n_valid=int(n_valid[k]),
            min_y_m=float(lo[1]), visible_height_m=vis_h, visible_centroid_m=vis_c,
            fine_label=obj.fine_label, semantic=obj.semantic, style=obj.style,
        ))
    return out


def render(scene: SceneSpec, camera: Camera, pose: Pose, noise: bool = True, seed: int = 0,
           quantized: bool | None = None, sensor: SensorModel | None = None,
           range_limits: bool = True) -> RenderedFrame:
    """Ray-cast one depth frame of ``scene`` and its ground truth.

    ``noise``: apply the sensor model (default the Kinect v1's: axial noise, shadows, edge
    and random dropout; :class:`~semsynth.sim.noise.KinectV2Noise` and
    :class:`~semsynth.sim.noise.RealSenseNoise` are the others).
    ``quantized``: round to the sensor's output steps (whole mm, or disparity steps when
    ``sensor.quantization == "disparity"``); None = only when ``noise``.
    ``range_limits``: no reading outside the sensor range (0.5-4.5 m), noisy or not.
    ``seed`` drives the noise only; the same inputs give the same frame.
    """
    sensor = sensor or KinectNoise()
    hits = cast(scene.compiled(), camera, pose)
    n_obj = len(scene.objects)
    exact = hits.depth
    if noise:
        owner_obj = np.where(hits.owner < n_obj, hits.owner, -1)
        depth, _ = sensor_noise(exact, camera, np.random.default_rng(seed), sensor, hits.cos_incidence, owner_obj)
    else:
        depth = exact.copy()
    if quantized if quantized is not None else noise:
        depth = quantize(depth, sensor, camera)
    if range_limits:
        depth = apply_range(depth, sensor)
    # per-part flags with a trailing entry for "no hit" (owner -1 picks it)
    ground = np.append(scene.is_ground_part(), False).take(hits.owner)
    is_object = np.append(np.arange(len(scene.is_ground_part())) < n_obj, False).take(hits.owner)
    # holes: floor structure (pit walls and bottom) or stairs going down, seen below y = 0;
    # other objects reaching below the floor (the no_ground wall) are not holes
    sinks = np.append([o.kind == "stairs_down" for o in scene.objects] + [True] * len(scene.floor), False)
    with np.errstate(invalid="ignore"):
        # 0.1 mm below the floor: well above float32 rounding of y (~1e-6 m at these depths)
        hole = sinks.take(hits.owner) & (hits.height < -1e-4)
    instance = np.where(is_object, hits.owner, -1).astype(np.int32)
    depth32 = depth.astype(np.float32, copy=False)
    objects = _object_truth(scene, hits, camera, pose, instance, np.isfinite(depth32))
    return RenderedFrame(
        depth=depth32, depth_exact=exact, ground_mask=ground, hole_mask=hole,
        instance=instance, objects=objects, pose=pose, camera=camera,
    )


def render_worn(scene: SceneSpec, sensor: str, seed: int) -> tuple[Camera, RenderedFrame]:
    """(camera, frame): ``scene`` seen by the ``sensor`` preset from its own pose, jittered as
    a worn camera sits on different people (height +-0.2 m, pitch +-5 deg, roll +-3 deg,
    seeded by ``seed``; chosen here to span chest and head mounts, not measured), with that
    sensor's noise model. The held-out rooms of benchmarks/real_frames.py and
    benchmarks/ground_rooms.py, and the tests that replay them, are drawn this way."""
    rng = np.random.default_rng(seed)
    base = scene.pose
    pose = Pose(base.height_m + rng.uniform(-0.2, 0.2), base.pitch_deg + rng.uniform(-5, 5), rng.uniform(-3, 3))
    cam = Camera.preset(sensor)
    return cam, render(scene, cam, pose, noise=True, seed=seed, sensor=SENSORS[sensor]())

"""Whole procedural rooms, furnished as rooms are, with the structure and clutter real frames hold.

:func:`make_scene` (semsynth.sim.scene) scatters pieces of furniture at random in an empty
box of walls. Real frames look different: chairs stand at tables, night stands by beds,
sofas and cupboards along walls, and around them are doors, windows, curtains, people,
plants, boxes, whiteboards and partitions -- the segments the classifier must learn to call
``other`` (issue #11 item 3). :func:`make_room` builds such a room in the ground frame, as a
:class:`~semsynth.sim.scene.SceneSpec` that :func:`~semsynth.sim.scene.render` ray-casts
with exact instance truth, and :func:`room_pose` draws a camera pose for it: a person's
chest camera (0.8-1.5 m, pitched 0-40 degrees down) or a low robot (0.5-0.7 m).

Room *styles* (dining room, office, ...) say which furniture groups and which structure a
room holds; :data:`ROOM_SPLITS` keeps whole styles apart between training, validation and
test, and the furniture inside a room comes from the matching furniture-style split
(:func:`furniture_styles`), so validation and test ask for rooms *and* furniture the model
never trained on. Every :class:`PlacedMesh` carries ``kind`` (a fine class, ``stairs_up`` /
``stairs_down``, or an other kind such as ``door``) and ``style``.

Sizes: Neufert, *Architects' Data* (door leaves 0.8-0.9 x 2.0-2.1 m, window sills at
0.8-1.0 m, dining chairs pulled 0.1-0.4 m from the table, walls 2.4-2.7 m), office
furniture catalogues (partitions 1.2-1.8 m wide, 1.2-1.7 m high; whiteboards 1.2-2.4 x
0.9-1.2 m), anthropometric tables for people (semsynth.learning.shapes.clutter).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

from semsynth.learning import shapes
from semsynth.learning.shapes import clutter
from semsynth.learning.shapes._parts import Builder, u
from semsynth.perception.camera import Pose
from semsynth.sim import primitives as prim
from semsynth.sim.scene import _RISE_M, _TREAD_M, PlacedMesh, SceneSpec

__all__ = ["GROUP_CLASSES", "OTHER_KINDS", "ROOM_SPLITS", "ROOM_STYLES", "furniture_styles", "make_room", "room_pose",
           "split_classes"]

# Things that are no furniture: every segment mostly on one of them is of class "other".
OTHER_KINDS: tuple[str, ...] = (
    "wall", "pillar", "door", "window", "curtain", "person", "plant", "boxes", "whiteboard", "partition",
    "lamp", "bin", "bag", "floor_pile", "leaning_board",
)

# Room styles: the furniture groups each holds and the other things around them.
# group names are keys of _GROUPS; ``others`` draws that many of the listed kinds.
ROOM_STYLES: dict[str, dict] = {
    "dining": dict(groups=["dining_table", "storage"], others=["door", "window", "curtain", "plant", "person"]),
    "living": dict(groups=["sofa_corner", "storage", "armchair"], others=["window", "curtain", "lamp", "plant",
                                                                         "person"]),
    "bedroom": dict(groups=["bed_corner", "storage"], others=["door", "window", "curtain", "bag", "floor_pile"]),
    "office": dict(groups=["desk_place", "desk_place", "storage"], others=["whiteboard", "partition", "boxes",
                                                                          "bin", "person", "door"]),
    "bathroom": dict(groups=["bath_corner"], others=["door", "bin", "window", "curtain"]),
    "hallway": dict(groups=["stairs", "bench_by_wall", "storage"], others=["door", "door", "person", "boxes",
                                                                          "pillar"]),
    "kitchen": dict(groups=["small_table", "storage", "storage", "bench_by_wall"],
                    others=["bin", "boxes", "door", "person", "window"]),
    "study": dict(groups=["desk_place", "sofa_corner", "storage", "bed_corner"],
                  others=["boxes", "lamp", "curtain", "whiteboard"]),
    "washroom": dict(groups=["bath_corner", "storage"], others=["door", "bin", "person"]),
    "lounge": dict(groups=["sofa_corner", "sofa_corner", "armchair"], others=["plant", "lamp", "person", "curtain",
                                                                            "pillar"]),
    "lab": dict(groups=["work_tables", "storage", "bench_by_wall"],
                others=["whiteboard", "partition", "boxes", "person", "bin", "door"]),
    "ensuite": dict(groups=["bed_corner", "bath_corner"], others=["door", "curtain", "bag", "plant"]),
}
# Whole room styles kept apart (issue #11: validation and test on held-out room styles).
ROOM_SPLITS: dict[str, tuple[str, ...]] = {
    "train": ("dining", "living", "bedroom", "office", "bathroom", "hallway"),
    "val": ("kitchen", "study", "washroom"),
    "test": ("lounge", "lab", "ensuite"),
}
assert sorted(sum(ROOM_SPLITS.values(), ())) == sorted(ROOM_STYLES)
# The furniture classes each group can place (stairs come by STAIRS_CHANCE in every room).
# Every split's styles must cover every class: a validation split without sofas fitted a
# threshold that never saw a sofa and broke its promise on the test lounges (issue #11,
# MODEL_CARD: 4.5 % wrong on validation, 12.2 % on test).
GROUP_CLASSES: dict[str, tuple[str, ...]] = {
    "dining_table": ("table", "chair"), "small_table": ("table", "desk", "chair", "stool"),
    "work_tables": ("table", "desk", "chair", "stool"), "desk_place": ("desk", "chair"),
    "storage": ("dresser", "wardrobe", "bookshelf", "night_stand"), "bed_corner": ("bed", "night_stand"),
    "sofa_corner": ("sofa", "table", "stool"), "armchair": ("chair", "sofa"), "bench_by_wall": ("bench",),
    "bath_corner": ("bathtub", "toilet"), "stairs": ("stairs",),
}


def split_classes(split: str) -> set[str]:
    """The furniture classes the rooms of a split can hold (stairs in every split)."""
    return {"stairs", *(c for st in ROOM_SPLITS[split] for g in ROOM_STYLES[st]["groups"] for c in GROUP_CLASSES[g])}

# Any room but the hallway (which always has a flight) gets a flight up or down with this
# chance, so every split holds stairs (assumed: a fifth of indoor views near a staircase).
STAIRS_CHANCE = 0.2
# Chest camera: 0.8-1.5 m and pitched 0-40 deg down (issue #11); a low robot 0.5-0.7 m,
# pitched 0-15 deg (the RealSense robot frame of ../shared/data/real is at ~0.6 m; the
# ground stage accepts camera heights from 0.5 m, DCGDParams).
CHEST_HEIGHT_M, CHEST_PITCH_DEG = (0.8, 1.5), (0.0, 40.0)
ROBOT_HEIGHT_M, ROBOT_PITCH_DEG = (0.5, 0.7), (0.0, 15.0)
ROBOT_SHARE = 0.25  # share of robot views (assumed)
_WALL_T = 0.1  # wall thickness (Neufert: 0.1 m partition walls)


def furniture_styles(fine: str, split: str) -> list[str]:
    """The furniture styles of one split: "test" the classifier's held-out styles
    (shapes.HELD_OUT); "val" about a fifth of the training styles (never the commonest
    kinds, shapes._ALWAYS_TRAIN), fixed by a seed; "train" the rest
    (:func:`semsynth.learning.shapes.split_styles`, where scenes find them too)."""
    return shapes.split_styles(fine, split)


@dataclass
class _Room:
    """A room under construction: its walls' extent and the footprints already taken."""

    rng: np.random.Generator
    split: str
    x0: float
    x1: float
    z0: float
    z1: float
    objects: list[PlacedMesh]
    taken: list[tuple[float, float, float, float]]  # (xmin, zmin, xmax, zmax)

    def free(self, box: tuple[float, float, float, float], margin: float = 0.05) -> bool:
        a0, b0, a1, b1 = box
        if a0 < self.x0 or a1 > self.x1 or b0 < self.z0 or b1 > self.z1:
            return False
        if a0 < 0.5 and a1 > -0.5 and b0 < 0.5 and b1 > -0.5:  # the camera stands here
            return False
        return all(a1 + margin <= c0 or c1 + margin <= a0 or b1 + margin <= d0 or d1 + margin <= b0
                   for c0, d0, c1, d1 in self.taken)

    def put(self, mesh: trimesh.Trimesh, kind: str, style: str | None, x: float, z: float, yaw: float,
            fine: str | None = None, check: bool = True) -> PlacedMesh | None:
        """Place ``mesh`` (centred on x = z = 0) at (x, z) turned by ``yaw``; None if it collides."""
        placed = prim.place(mesh, x, z, yaw)
        lo, hi = placed.bounds
        box = (lo[0], lo[2], hi[0], hi[2])
        if check and not self.free(box):
            return None
        self.taken.append(box)
        obj = PlacedMesh(placed, kind, fine_label=fine, style=style)
        self.objects.append(obj)
        return obj

    def piece(self, fine: str) -> tuple[trimesh.Trimesh, str]:
        opts = furniture_styles(fine, self.split)
        style = str(opts[int(self.rng.integers(len(opts)))])
        return shapes.generate(fine, self.rng, style), style

    def wall_spot(self, depth: float, width: float) -> tuple[float, float, float] | None:
        """(x, z, yaw) of a piece ``depth`` deep and ``width`` wide with its back to a wall
        (left, right or back), its front (+z of the piece) facing into the room."""
        rng = self.rng
        side = ("left", "right", "back")[int(rng.integers(3))]
        gap = rng.uniform(0.01, 0.08)
        if side == "back":
            lo, hi = self.x0 + width / 2, self.x1 - width / 2
            if lo >= hi:
                return None
            return rng.uniform(lo, hi), self.z1 - depth / 2 - gap, math.pi
        lo, hi = max(self.z0, 0.8) + width / 2, self.z1 - width / 2
        if lo >= hi:
            return None
        z = rng.uniform(lo, hi)
        if side == "left":
            return self.x0 + depth / 2 + gap, z, math.pi / 2
        return self.x1 - depth / 2 - gap, z, -math.pi / 2

    def against_wall(self, mesh: trimesh.Trimesh, kind: str, style: str | None, fine: str | None,
                     tries: int = 12) -> PlacedMesh | None:
        w, _, d = mesh.extents
        for _ in range(tries):
            spot = self.wall_spot(d, w)
            if spot is not None:
                obj = self.put(mesh, kind, style, *spot, fine=fine)
                if obj is not None:
                    return obj
        return None

    def middle(self, mesh: trimesh.Trimesh, kind: str, style: str | None, fine: str | None,
               tries: int = 20, yaw: float | None = None, clearance: float = 0.0) -> PlacedMesh | None:
        """Free-standing, 1.2-4 m ahead (inside the pin area's 0.8-4.0 m once seen)."""
        for _ in range(tries):
            z = self.rng.uniform(max(self.z0, 1.2), min(self.z1, 4.0))
            x = self.rng.uniform(self.x0, self.x1)
            a = self.rng.uniform(-math.pi, math.pi) if yaw is None else yaw
            r = 0.5 * float(np.hypot(mesh.extents[0], mesh.extents[2])) + clearance
            if not self.free((x - r, z - r, x + r, z + r), margin=0.0):
                continue
            obj = self.put(mesh, kind, style, x, z, a, fine=fine)
            if obj is not None:
                return obj
        return None


# ------------------------------------------------------------------ furniture groups


def _seat_around(room: _Room, table: PlacedMesh, n: int, seat: str = "chair") -> None:
    """Up to ``n`` seats around a table, facing it, pulled out 0.1-0.4 m (Neufert)."""
    lo, hi = table.mesh.bounds
    cx, cz = (lo[0] + hi[0]) / 2, (lo[2] + hi[2]) / 2
    hx, hz = (hi[0] - lo[0]) / 2, (hi[2] - lo[2]) / 2
    sides = [(0, 1), (0, -1), (1, 0), (-1, 0)]
    room.rng.shuffle(sides)
    for k in range(n):
        sx, sz = sides[k % 4]
        mesh, style = room.piece(seat)
        d = mesh.extents[2] / 2 + room.rng.uniform(0.1, 0.4) - (0.15 if seat == "chair" else 0.0)
        along = room.rng.uniform(-0.3, 0.3) * (hx if sz else hz)
        x = cx + sx * (hx + d) + (along if sz else 0.0)
        z = cz + sz * (hz + d) + (0.0 if sz else along)
        yaw = math.atan2(-sx, -sz) + room.rng.uniform(-0.3, 0.3)  # front towards the table
        room.put(mesh, seat, style, x, z, yaw, fine=seat)


def _dining_table(room: _Room) -> None:
    mesh, style = room.piece("table")
    t = room.middle(mesh, "table", style, "table", yaw=room.rng.choice([0.0, math.pi / 2]) + room.rng.uniform(-0.3, 0.3),
                    clearance=0.5)
    if t is not None:
        _seat_around(room, t, int(room.rng.integers(2, 7)))


def _small_table(room: _Room) -> None:
    fine = "table" if room.rng.random() < 0.7 else "desk"
    mesh, style = room.piece(fine)
    t = room.middle(mesh, fine, style, fine, clearance=0.4)
    if t is not None:
        _seat_around(room, t, int(room.rng.integers(1, 4)), seat="stool" if room.rng.random() < 0.4 else "chair")


def _work_tables(room: _Room) -> None:
    for _ in range(int(room.rng.integers(1, 3))):
        fine = "table" if room.rng.random() < 0.5 else "desk"
        mesh, style = room.piece(fine)
        t = room.against_wall(mesh, fine, style, fine) if room.rng.random() < 0.5 else \
            room.middle(mesh, fine, style, fine, clearance=0.3)
        if t is not None:
            _seat_around(room, t, int(room.rng.integers(0, 3)), seat="stool" if room.rng.random() < 0.5 else "chair")


def _desk_place(room: _Room) -> None:
    mesh, style = room.piece("desk")
    d = room.against_wall(mesh, "desk", style, "desk")
    if d is None:
        return
    lo, hi = d.mesh.bounds
    c = (lo + hi) / 2
    # the chair in front of the desk, towards the room's middle
    to_mid = np.array([(room.x0 + room.x1) / 2 - c[0], (room.z0 + room.z1) / 2 - c[2]])
    if abs(to_mid[0]) > abs(to_mid[1]) and (hi[0] - lo[0]) < (hi[2] - lo[2]):
        n = np.array([np.sign(to_mid[0]), 0.0])
    else:
        n = np.array([0.0, np.sign(to_mid[1]) or -1.0])
    chair, cst = room.piece("chair")
    half = (hi[0] - lo[0]) / 2 if n[0] else (hi[2] - lo[2]) / 2
    off = half + room.rng.uniform(0.05, 0.35)
    room.put(chair, "chair", cst, c[0] + n[0] * off, c[2] + n[1] * off,
             math.atan2(-n[0], -n[1]) + room.rng.uniform(-0.5, 0.5), fine="chair")


def _storage(room: _Room) -> None:
    fine = ("dresser", "wardrobe", "bookshelf", "night_stand")[int(room.rng.integers(4))]
    mesh, style = room.piece(fine)
    room.against_wall(mesh, fine, style, fine)


def _bed_corner(room: _Room) -> None:
    mesh, style = room.piece("bed")
    b = room.against_wall(mesh, "bed", style, "bed")
    if b is None:
        return
    # night stands on either side of the headboard (the bed's -z end, against the wall)
    lo, hi = b.mesh.bounds
    for _ in range(int(room.rng.integers(0, 3))):
        ns, nst = room.piece("night_stand")
        w, _, d = ns.extents
        head = b.mesh.vertices[np.argmax(b.mesh.vertices[:, 1])]  # top of the headboard: its end
        if abs(head[0] - (lo[0] + hi[0]) / 2) > abs(head[2] - (lo[2] + hi[2]) / 2):  # bed runs along x
            x = lo[0] + d / 2 + 0.02 if head[0] < (lo[0] + hi[0]) / 2 else hi[0] - d / 2 - 0.02
            z = (lo[2] - w / 2 - 0.05) if room.rng.random() < 0.5 else (hi[2] + w / 2 + 0.05)
            yaw = math.pi / 2 if head[0] < (lo[0] + hi[0]) / 2 else -math.pi / 2
        else:
            z = lo[2] + d / 2 + 0.02 if head[2] < (lo[2] + hi[2]) / 2 else hi[2] - d / 2 - 0.02
            x = (lo[0] - w / 2 - 0.05) if room.rng.random() < 0.5 else (hi[0] + w / 2 + 0.05)
            yaw = 0.0 if head[2] < (lo[2] + hi[2]) / 2 else math.pi
        room.put(ns, "night_stand", nst, x, z, yaw, fine="night_stand")


def _sofa_corner(room: _Room) -> None:
    mesh, style = room.piece("sofa")
    s = room.against_wall(mesh, "sofa", style, "sofa")
    if s is None:
        return
    # a low table or a stool in front of it (a coffee table stands 0.3-0.5 m off the seat)
    fine = "table" if room.rng.random() < 0.6 else "stool"
    t, tst = room.piece(fine)
    room.middle(t, fine, tst, fine, tries=10)


def _armchair(room: _Room) -> None:
    fine = "chair" if room.rng.random() < 0.6 else "sofa"
    mesh, style = room.piece(fine)
    room.middle(mesh, fine, style, fine) if room.rng.random() < 0.5 else room.against_wall(mesh, fine, style, fine)


def _bench_by_wall(room: _Room) -> None:
    mesh, style = room.piece("bench")
    room.against_wall(mesh, "bench", style, "bench")


def _bath_corner(room: _Room) -> None:
    mesh, style = room.piece("bathtub")
    room.against_wall(mesh, "bathtub", style, "bathtub")
    mesh, style = room.piece("toilet")
    room.against_wall(mesh, "toilet", style, "toilet")


_GROUPS: dict[str, Callable[[_Room], None]] = {
    "dining_table": _dining_table, "small_table": _small_table, "work_tables": _work_tables,
    "desk_place": _desk_place, "storage": _storage, "bed_corner": _bed_corner, "sofa_corner": _sofa_corner,
    "armchair": _armchair, "bench_by_wall": _bench_by_wall, "bath_corner": _bath_corner,
}
assert set(GROUP_CLASSES) == {*_GROUPS, "stairs"}


def _stairs(room: _Room, floor_hole: list) -> None:
    """A flight up against the back of the room, or a stairwell going down in the floor."""
    rng = room.rng
    if rng.random() < 0.5:
        mesh, style = room.piece("stairs")
        lo, hi = mesh.bounds
        z0 = rng.uniform(1.4, 2.6)
        x = rng.uniform(-0.4, 0.4)
        mesh.apply_translation((x - (lo[0] + hi[0]) / 2, 0.0, z0 - lo[2]))
        lo, hi = mesh.bounds
        room.z1 = max(room.z1, hi[2] + 0.15)
        room.x0, room.x1 = min(room.x0, lo[0] - 0.1), max(room.x1, hi[0] + 0.1)
        room.taken.append((lo[0], lo[2], hi[0], hi[2]))
        room.objects.append(PlacedMesh(mesh, "stairs_up", fine_label="stairs", style=style))
        return
    n = int(rng.integers(4, 11))
    rise, tread, width = rng.uniform(*_RISE_M), rng.uniform(*_TREAD_M), rng.uniform(0.8, 1.4)
    z0, x = rng.uniform(1.0, 1.8), rng.uniform(-0.3, 0.3)
    length = n * tread + rng.uniform(0.3, 1.0)
    hole = (x - width / 2, x + width / 2, z0, z0 + length)
    room.z1 = max(room.z1, z0 + length + 0.3)
    room.taken.append((hole[0] - 0.1, hole[2], hole[1] + 0.1, hole[3]))
    floor_hole.append((hole, n * rise))
    room.objects.append(PlacedMesh(prim.stairs_down(n, rise, tread, width, x, z0), "stairs_down",
                                   fine_label="stairs", style="stairwell"))


# ------------------------------------------------------------------ other things


def _door(room: _Room) -> None:
    """A door leaf in a wall: shut (a few cm proud of the wall, with its frame) or ajar."""
    rng = room.rng
    b = Builder()
    w, h, t = u(rng, 0.8, 0.9), u(rng, 2.0, 2.1), 0.04
    ajar = rng.random() < 0.5
    if ajar:
        a = u(rng, 0.3, 1.5)  # opening angle, rad
        c, s = math.cos(a), math.sin(a)
        b.tilted_box(np.array([w / 2 * c, h / 2, w / 2 * s]), np.array([w, h, t]),
                     np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]], float))
    else:
        b.box(0, 0, 0, w, h, t)
        for sx in (-1, 1):  # the frame's jambs and head
            b.box(sx * (w / 2 + 0.04), 0, 0.01, 0.07, h + 0.05, 0.03)
        b.box(0, h, 0.01, w + 0.15, 0.05, 0.03)
    room.against_wall(b.mesh(), "door", "ajar" if ajar else "shut", None)


def _window(room: _Room) -> None:
    """A window on a wall, as a depth camera sees one: the sill and the frame (glass gives
    no reading) over 0.8-1.0 m (Neufert's sill heights)."""
    rng = room.rng
    b = Builder()
    w, h, y0 = u(rng, 0.8, 2.0), u(rng, 1.0, 1.5), u(rng, 0.8, 1.0)
    b.box(0, y0, 0.0, w + 0.1, 0.04, u(rng, 0.15, 0.3))
    for sx in (-1, 1):
        b.box(sx * w / 2, y0, -0.05, 0.06, h, 0.06)
    b.box(0, y0 + h, -0.05, w, 0.06, 0.06)
    if rng.random() < 0.5:  # a radiator under it
        b.box(0, 0.12, -0.05, w * 0.8, y0 - 0.2, 0.1)
    room.against_wall(b.mesh(), "window", "sill", None)


def _whiteboard(room: _Room) -> None:
    rng = room.rng
    b = Builder()
    w, h = u(rng, 1.2, 2.4), u(rng, 0.9, 1.2)
    if rng.random() < 0.5:  # on the wall
        b.box(0, u(rng, 0.8, 1.0), 0, w, h, 0.02)
        b.box(0, u(rng, 0.75, 0.8), 0.04, w * 0.6, 0.03, 0.08)
        style = "wall"
    else:  # on a mobile stand
        y0 = u(rng, 0.7, 0.9)
        b.box(0, y0, 0, w, h, 0.03)
        for sx in (-1, 1):
            b.box(sx * (w / 2 - 0.05), 0.05, 0, 0.04, y0 + h - 0.05, 0.04)
            b.box(sx * (w / 2 - 0.05), 0.0, 0, 0.06, 0.05, 0.6)
        style = "stand"
    mesh = b.mesh()
    room.against_wall(mesh, "whiteboard", style, None) if style == "wall" else \
        room.middle(mesh, "whiteboard", style, None)


def _partition(room: _Room) -> None:
    rng = room.rng
    b = Builder()
    w, h = u(rng, 1.2, 1.8), u(rng, 1.2, 1.7)
    b.box(0, 0.04, 0, w, h, 0.05)
    for sx in (-1, 1):
        b.box(sx * (w / 2 - 0.1), 0.0, 0, 0.06, 0.04, 0.5)
    room.middle(b.mesh(), "partition", "panel", None)


def _boxes(room: _Room) -> None:
    """Cardboard boxes: a stack of one to three, 0.3-0.6 m (moving boxes), or small ones."""
    rng = room.rng
    if rng.random() < 0.5:
        room.middle(clutter.generate(rng, "small_boxes"), "boxes", "small", None)
        return
    b = Builder()
    y = 0.0
    for _ in range(int(rng.integers(1, 4))):
        sx, sy, sz = u(rng, 0.3, 0.6), u(rng, 0.25, 0.45), u(rng, 0.3, 0.5)
        b.box(u(rng, -0.05, 0.05), y, u(rng, -0.05, 0.05), sx, sy, sz, yaw=u(rng, -0.3, 0.3))
        y += sy
    mesh = b.mesh()
    room.against_wall(mesh, "boxes", "moving", None) if rng.random() < 0.5 else \
        room.middle(mesh, "boxes", "moving", None)


def _pillar(room: _Room) -> None:
    s = room.rng.uniform(0.3, 0.5)
    room.against_wall(trimesh.creation.box(extents=(s, 2.5, s), transform=trimesh.transformations.translation_matrix(
        (0, 1.25, 0))), "pillar", "square", None)


def _clutter(kind: str) -> Callable[[_Room], None]:
    def add(room: _Room) -> None:
        mesh = clutter.generate(room.rng, kind)
        if kind == "curtain":
            room.against_wall(mesh, kind, kind, None)
        else:
            room.middle(mesh, kind, kind, None) if room.rng.random() < 0.6 else \
                room.against_wall(mesh, kind, kind, None)
    return add


_OTHERS: dict[str, Callable[[_Room], None]] = {
    "door": _door, "window": _window, "whiteboard": _whiteboard, "partition": _partition, "boxes": _boxes,
    "pillar": _pillar,
    **{k: _clutter(k) for k in ("curtain", "person", "plant", "lamp", "bin", "bag", "floor_pile", "leaning_board")},
}
assert set(_OTHERS) | {"wall"} == set(OTHER_KINDS)


# ------------------------------------------------------------------ the room


def make_room(seed: int, style: str | None = None, split: str = "train", extra_groups: int = 0) -> SceneSpec:
    """A furnished room of ``style`` (drawn from the split's styles if None), the same for
    the same seed; furniture from the split's furniture styles. The camera stands at the
    origin looking along +z; the room is turned about it by up to 35 degrees so walls and
    furniture are seen at every angle. ``scene.kind`` is "room:STYLE".

    ``extra_groups`` adds that many furniture groups drawn from all groups (any style), where
    they fit: denser rooms for training, where most segments would otherwise be walls,
    doors and people (issue #11: 60 % of the segments were ``other``)."""
    if split not in ROOM_SPLITS:
        raise ValueError(f"unknown split {split!r} (train, val or test)")
    rng = np.random.default_rng(seed)
    if style is None:
        pool = ROOM_SPLITS[split]
        style = pool[int(rng.integers(len(pool)))]
    if style not in ROOM_STYLES:
        raise ValueError(f"unknown room style {style!r} (known: {', '.join(ROOM_STYLES)})")
    spec = ROOM_STYLES[style]
    width = rng.uniform(3.2, 6.0)
    x0 = -rng.uniform(0.3, 0.7) * width
    room = _Room(rng, split, x0, x0 + width, -rng.uniform(0.5, 1.5), rng.uniform(3.0, 6.0), [], [])
    holes: list = []
    groups = list(spec["groups"])
    if style == "hallway":
        groups.remove("stairs")
        _stairs(room, holes)
    elif rng.random() < STAIRS_CHANCE:
        _stairs(room, holes)
    names = sorted(_GROUPS)
    groups += [names[int(rng.integers(len(names)))] for _ in range(extra_groups)]
    for g in groups:
        _GROUPS[g](room)
    n_other = int(rng.integers(2, len(spec["others"]) + 2))
    for _ in range(n_other):
        kind = spec["others"][int(rng.integers(len(spec["others"])))]
        _OTHERS[kind](room)
    # walls last: the stairs may have moved them; wall height 2.4-2.7 m (Neufert)
    h = rng.uniform(2.4, 2.7)
    t = _WALL_T
    walls = [
        prim.box_between((room.x0 - t, 0.0, room.z0 - t), (room.x0, h, room.z1 + t)),
        prim.box_between((room.x1, 0.0, room.z0 - t), (room.x1 + t, h, room.z1 + t)),
        prim.box_between((room.x0, 0.0, room.z1), (room.x1, h, room.z1 + t)),
        prim.box_between((room.x0, 0.0, room.z0 - t), (room.x1, h, room.z0)),
    ]
    objects = [PlacedMesh(w, "wall", style="wall") for w in walls] + room.objects
    extent = (room.x0, room.x1, room.z0, room.z1)
    floor = []
    if holes:
        (hole, depth), = holes
        floor = prim.floor_with_hole(extent, hole) + prim.pit(hole, depth)
    else:
        floor = prim.floor_with_hole(extent, None)
    yaw = rng.uniform(-math.radians(35), math.radians(35))
    turn = prim._yaw_matrix(yaw)
    for o in objects:
        o.mesh.apply_transform(turn)
    for f in floor:
        f.apply_transform(turn)
    return SceneSpec(objects=objects, floor=floor, kind=f"room:{style}", seed=seed, pose=room_pose(rng))


def room_pose(rng: np.random.Generator) -> Pose:
    """A chest camera (0.8-1.5 m, pitched 0-40 deg down) or, a quarter of the time, a low
    robot (0.5-0.7 m, 0-15 deg); roll within 4 deg (a body-worn mount sways)."""
    if rng.random() < ROBOT_SHARE:
        return Pose(rng.uniform(*ROBOT_HEIGHT_M), rng.uniform(*ROBOT_PITCH_DEG), rng.uniform(-2, 2))
    return Pose(rng.uniform(*CHEST_HEIGHT_M), rng.uniform(*CHEST_PITCH_DEG), rng.uniform(-4, 4))

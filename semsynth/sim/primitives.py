"""Mesh primitives for synthetic scenes, all in the ground frame (x right, y up, z forward, floor y = 0).

Everything is a closed ``trimesh.Trimesh`` so that one ray caster handles every part of a
scene; the stairs are unions of solid blocks (one per step) because a block from the floor
to the tread gives both the riser and the tread that a depth camera sees.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh


def _yaw_matrix(yaw_rad: float) -> np.ndarray:
    """4 x 4 rotation about the ground frame's y axis (up)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = c, s, -s, c
    return m


def place(mesh: trimesh.Trimesh, x: float, z: float, yaw_rad: float = 0.0, y: float = 0.0) -> trimesh.Trimesh:
    """Rotate ``mesh`` about the vertical axis through the origin, then move it to (x, y, z)."""
    out = mesh.copy()
    out.apply_transform(_yaw_matrix(yaw_rad))
    out.apply_translation((x, y, z))
    return out


def box(size_xyz: tuple[float, float, float], x: float, z: float, yaw_rad: float = 0.0,
        bottom_y: float = 0.0) -> trimesh.Trimesh:
    """Axis-aligned box of ``size_xyz`` (width, height, depth) standing on ``bottom_y``."""
    sx, sy, sz = size_xyz
    mesh = trimesh.creation.box(extents=(sx, sy, sz))
    mesh.apply_translation((0.0, bottom_y + sy / 2.0, 0.0))
    return place(mesh, x, z, yaw_rad)


def box_between(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    """Axis-aligned box spanning the corners ``lo`` and ``hi`` (ground frame)."""
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    mesh = trimesh.creation.box(extents=hi_a - lo_a)
    mesh.apply_translation((lo_a + hi_a) / 2.0)
    return mesh


def cylinder(radius: float, height: float, x: float, z: float, bottom_y: float = 0.0,
             sections: int = 48) -> trimesh.Trimesh:
    """Upright cylinder standing on ``bottom_y``.

    48 sections keep the facet error of the silhouette below 0.3 % of the radius
    (1 - cos(pi / 48) = 0.21 %), i.e. under a millimetre for furniture-size radii.
    """
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    # trimesh builds cylinders along z; stand it up along y.
    mesh.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, (1, 0, 0)))
    mesh.apply_translation((x, bottom_y + height / 2.0, z))
    return mesh


def floor_rect(x0: float, x1: float, z0: float, z1: float, y: float = 0.0) -> trimesh.Trimesh:
    """A horizontal rectangle (two triangles) facing up, at height ``y``."""
    vertices = np.array([[x0, y, z0], [x1, y, z0], [x1, y, z1], [x0, y, z1]], dtype=float)
    faces = np.array([[0, 2, 1], [0, 3, 2]])
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def floor_with_hole(extent: tuple[float, float, float, float],
                    hole: tuple[float, float, float, float] | None) -> list[trimesh.Trimesh]:
    """The floor rectangle ``extent`` = (x0, x1, z0, z1) minus the rectangle ``hole``, as up to 4 pieces."""
    x0, x1, z0, z1 = extent
    if hole is None:
        return [floor_rect(x0, x1, z0, z1)]
    hx0, hx1, hz0, hz1 = hole
    pieces = [
        (x0, x1, z0, hz0),  # in front of the hole (towards the camera)
        (x0, x1, hz1, z1),  # behind it
        (x0, hx0, hz0, hz1),  # left of it
        (hx1, x1, hz0, hz1),  # right of it
    ]
    return [floor_rect(a, b, c, d) for a, b, c, d in pieces if b - a > 1e-9 and d - c > 1e-9]


def pit(hole: tuple[float, float, float, float], depth_m: float) -> list[trimesh.Trimesh]:
    """The walls and bottom of a rectangular pit under ``hole``, ``depth_m`` below the floor.

    The pit is open at the top; its sides are vertical rectangles from y = -depth to 0.
    """
    hx0, hx1, hz0, hz1 = hole
    y0 = -depth_m
    parts = [floor_rect(hx0, hx1, hz0, hz1, y=y0)]

    def wall(p0, p1) -> trimesh.Trimesh:
        (ax, az), (bx, bz) = p0, p1
        v = np.array([[ax, y0, az], [bx, y0, bz], [bx, 0.0, bz], [ax, 0.0, az]], dtype=float)
        return trimesh.Trimesh(vertices=v, faces=np.array([[0, 1, 2], [0, 2, 3]]), process=False)

    parts += [wall((hx0, hz0), (hx1, hz0)), wall((hx1, hz0), (hx1, hz1)),
              wall((hx1, hz1), (hx0, hz1)), wall((hx0, hz1), (hx0, hz0))]
    return parts


def stairs_up(n_steps: int, rise_m: float, tread_m: float, width_m: float, x: float, z: float,
              yaw_rad: float = 0.0) -> trimesh.Trimesh:
    """A straight flight going up away from the camera; its first riser is at ``z`` (before yaw).

    Step k is a solid block from the floor to (k + 1) * rise, spanning the rest of the flight.
    """
    blocks = []
    run = n_steps * tread_m
    for k in range(n_steps):
        blocks.append(box_between((-width_m / 2, 0.0, k * tread_m), (width_m / 2, (k + 1) * rise_m, run)))
    mesh = trimesh.util.concatenate(blocks)
    return place(mesh, x, z, yaw_rad)


def stairs_down(n_steps: int, rise_m: float, tread_m: float, width_m: float, x: float,
                z: float) -> trimesh.Trimesh:
    """A straight flight going down away from the camera, starting at the floor edge ``z``.

    Tread k lies at y = -(k + 1) * rise over z in [z + k * tread, z + (k + 1) * tread]; each step
    is a block from the pit bottom (-n * rise) up to its tread. Meant to sit in a :func:`pit`.
    """
    bottom = -n_steps * rise_m
    blocks = []
    for k in range(n_steps - 1):  # the last tread is the pit bottom itself
        top = -(k + 1) * rise_m
        blocks.append(box_between((x - width_m / 2, bottom, z + k * tread_m),
                                  (x + width_m / 2, top, z + (k + 1) * tread_m)))
    return trimesh.util.concatenate(blocks)

"""Scene synthesis: objects in the ground frame drawn onto the pin area.

The mapping is the paper's (section "Scene synthesis"): the camera's view field between
``l`` and ``L`` is a trapezoid on the floor, and the pin area is the same trapezoid scaled
uniformly, ``u = d' x / d`` and ``v = d' (z - l) / d`` with ``d'`` the small base of the
pin area and ``d`` the width of the view field at ``l``. With a device whose trapezoid
has height ``H`` that scale is ``s = d'/d = H / (L - l)`` millimetres per metre. The
small base is at the reader (the bottom rows); row 0 is the far side.

Pin levels (paper, with 3/4/5 for labels so a label never sits at its footprint's
level, see issue #2): -1 inactive (outside the trapezoid), 0 hole, 1 ground or neutral,
2 an object's footprint, 3/4/5 its label, raised to its height class. A device with fewer
levels (the Graphiti's 5 heights, the binary Dot Pad) gets its own levels through
:func:`device_levels`, so a frame for a device is what that device can show.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from semsynth.tactile.device import DeviceSpec
from semsynth.tactile.device.fit import SOURCE_LEVELS, quantise
from semsynth.tactile.labels import LabelSet
from semsynth.tactile.scene import SceneObject

INACTIVE, HOLE, GROUND, FOOTPRINT = -1, 0, 1, 2
LABEL_BASE = 3  # height class 0/1/2 -> level 3/4/5

# Paper, section "Scene synthesis": "The values of l, L for the Kinect sensor are 80cm and 400cm",
# the same range as its pass-through filter (800-4000 mm).
NEAR_M = 0.8
FAR_M = 4.0
# Half the horizontal view angle, as tan, when no camera is given: the basisr trapezoid
# (small base 50 mm for a 183.52 mm height over 0.8-4.0 m) implies a 0.872 m wide view at
# 0.8 m, tan = 0.545, which is the Kinect v1's 57 degree field (maker's data: 57 x 43
# degrees). The pipeline passes its camera's own value (Camera.tan_half_hfov).
TAN_HALF_HFOV = 0.545


@dataclass(frozen=True)
class ViewField:
    """The floor area that the pin area shows: depths from ``near_m`` to ``far_m``."""

    near_m: float = NEAR_M
    far_m: float = FAR_M
    # the camera's horizontal half view angle as tan: the view field's width at depth z is 2 z tan
    tan_half_hfov: float = TAN_HALF_HFOV

    def __post_init__(self) -> None:
        if not (0 <= self.near_m < self.far_m):
            raise ValueError(f"view field needs 0 <= near < far, got {self.near_m}, {self.far_m}")
        if not self.tan_half_hfov > 0:
            raise ValueError(f"view field needs a positive tan_half_hfov, got {self.tan_half_hfov}")


@dataclass
class Placement:
    """Where an object landed on the device (filled in by :func:`synthesize_pins`)."""

    id: int
    pin: tuple[int, int] | None  # (row, col) of the label centre, None when off the area
    footprint_pins: int
    label_drawn: bool
    warnings: list[str] = field(default_factory=list)


class PinMapper:
    """Ground-frame (x, z) in metres <-> fractional pin (row, col) on a device."""

    def __init__(self, device: DeviceSpec, view: ViewField | None = None):
        self.device = device
        self.view = view or ViewField()
        span = self.view.far_m - self.view.near_m
        tan = self.view.tan_half_hfov
        if device.shape == "trapezoid":
            self.scale_mm_per_m = float(device.height_mm) / span
            # The trapezoid stands for a view of half angle tan_dev (its small base is the
            # view's width at l: paper, u = d' x / d). A wider camera (Kinect v2: tan 0.70,
            # RealSense: 0.83, against basisr's 0.545) is squeezed across by tan_dev / tan so
            # that all it sees lands on the area; depth keeps its scale (distances ahead
            # stay true). A narrower camera is not stretched.
            tan_dev = float(device.small_base_mm) / (2.0 * self.scale_mm_per_m * max(self.view.near_m, 1e-6))
            self.x_scale_mm_per_m = self.scale_mm_per_m * min(1.0, tan_dev / tan)
        else:
            # A rectangle shows the whole view-field trapezoid, as large as fits.
            far_width_m = 2.0 * self.view.far_m * tan
            self.scale_mm_per_m = min(device.depth_mm / span, device.width_mm / far_width_m)
            self.x_scale_mm_per_m = self.scale_mm_per_m
        self.x0_mm = device.width_mm / 2.0
        if device.shape == "trapezoid":
            # DeviceSpec.active_mask: large base (z = far) along y = 0, small base (z = near) at y = height
            self.y_near_mm = float(device.height_mm)
        else:
            # the view field's trapezoid centred in the rectangle
            self.y_near_mm = 0.5 * (device.depth_mm + span * self.scale_mm_per_m)

    def to_pin(self, xz_m: np.ndarray) -> np.ndarray:
        """(N, 2) [x, z] metres -> (N, 2) fractional [row, col] (pin centres at integers)."""
        xz = np.asarray(xz_m, dtype=np.float64).reshape(-1, 2)
        p = self.device.pitch_mm
        x_mm = self.x0_mm + self.x_scale_mm_per_m * xz[:, 0]
        y_mm = self.y_near_mm - self.scale_mm_per_m * (xz[:, 1] - self.view.near_m)
        return np.stack([y_mm / p - 0.5, x_mm / p - 0.5], axis=1)

    def to_ground(self, rc: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_pin`: (N, 2) [row, col] -> (N, 2) [x, z] metres."""
        rc = np.asarray(rc, dtype=np.float64).reshape(-1, 2)
        p = self.device.pitch_mm
        x_mm = (rc[:, 1] + 0.5) * p
        y_mm = (rc[:, 0] + 0.5) * p
        x = (x_mm - self.x0_mm) / self.x_scale_mm_per_m
        z = self.view.near_m + (self.y_near_mm - y_mm) / self.scale_mm_per_m
        return np.stack([x, z], axis=1)

    def pin_index(self, xz_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest pin (row, col) for each point and whether it falls on the grid."""
        rc = np.rint(self.to_pin(xz_m)).astype(np.int64)
        r, c = rc[:, 0], rc[:, 1]
        inside = (r >= 0) & (r < self.device.rows) & (c >= 0) & (c < self.device.cols)
        return r, c, inside


def blank_frame(device: DeviceSpec) -> np.ndarray:
    """Every active pin at ground level, inactive pins at -1."""
    frame = np.full((device.rows, device.cols), INACTIVE, dtype=np.int8)
    frame[device.active_mask()] = GROUND
    return frame


def _fill_polygon(mask: np.ndarray, rc: np.ndarray) -> None:
    """Raster a polygon given in fractional pin coordinates into ``mask`` (uint8)."""
    shift = 4  # cv2 sub-pixel bits: polygon vertices at 1/16 pin
    pts = np.rint(rc[:, ::-1] * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
    if len(pts) >= 3:
        cv2.fillPoly(mask, [pts], 1, lineType=cv2.LINE_8, shift=shift)
    cv2.polylines(mask, [pts], True, 1, lineType=cv2.LINE_8, shift=shift)


def _place_stamp(
    free: np.ndarray, stamp: np.ndarray, centre: tuple[int, int], search: int = 6
) -> tuple[int, int] | None:
    """Nearest centre (within ``search`` pins) where the whole cell of ``stamp`` is ``free``.

    ``free`` is the active area minus the cells of labels already drawn (and a one-pin
    margin around them), so two labels never overlap or touch: a label with a
    neighbour's pins in it reads as a third, wrong label.
    """
    h, w = stamp.shape
    # the whole cell, '.' pins included: they must read as the footprint, not as a
    # neighbour's label or the trapezoid's edge
    cells = np.argwhere(np.ones_like(stamp, dtype=bool)) - np.array([h // 2, w // 2])
    rows, cols = free.shape
    best = None
    for dist in range(search + 1):
        for dr in range(-dist, dist + 1):
            for dc in range(-dist, dist + 1):
                if max(abs(dr), abs(dc)) != dist:
                    continue
                r0, c0 = centre[0] + dr, centre[1] + dc
                rr, cc = cells[:, 0] + r0, cells[:, 1] + c0
                if (rr < 0).any() or (rr >= rows).any() or (cc < 0).any() or (cc >= cols).any():
                    continue
                if free[rr, cc].all():
                    cand = (dr * dr + dc * dc, (r0, c0))
                    if best is None or cand < best:
                        best = cand
        if best is not None:
            return best[1]
    return None


def _height_level(obj: SceneObject) -> int:
    """The height class clipped to 0..2 (np.clip on one number cost ~10 us here, 33 times a frame)."""
    return min(max(int(obj.height_class), 0), 2)


def _pin_shapes(mapper: PinMapper, objects: list[SceneObject]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each object's footprint polygon and centroid in fractional pin (row, col): one
    :meth:`PinMapper.to_pin` call for all of them (the same numbers; ~20 us a call here)."""
    if not objects:
        return []
    parts = [np.asarray(o.footprint_m, dtype=np.float64).reshape(-1, 2) for o in objects]
    centres = np.asarray([np.asarray(o.centroid_m)[[0, 2]] for o in objects], dtype=np.float64)
    rc = mapper.to_pin(np.concatenate([*parts, centres]))
    ends = np.cumsum([len(p) for p in parts])
    return [(rc[e - len(p) : e], rc[ends[-1] + i]) for i, (p, e) in enumerate(zip(parts, ends, strict=True))]


def _apply_stamp(frame: np.ndarray, stamp: np.ndarray, centre: tuple[int, int]) -> None:
    h, w = stamp.shape
    r0, c0 = centre[0] - h // 2, centre[1] - w // 2
    sub = frame[r0 : r0 + h, c0 : c0 + w]
    keep = stamp >= 0
    sub[keep] = stamp[keep]


def synthesize_pins(
    objects: list[SceneObject],
    device: DeviceSpec,
    label_set: LabelSet | None,
    holes_xz_m: np.ndarray | None = None,
    view: ViewField | None = None,
) -> tuple[np.ndarray, list[Placement]]:
    """Draw the semantic scene: ground, holes, footprints, then each object's label.

    ``objects`` need ``footprint_m`` and ``centroid_m`` (ground frame, metres); the
    frame is (rows, cols) int8 in the levels of the module docstring, and there is one
    :class:`Placement` per object, in order.

    An object with a semantic label gets its footprint at level 2 and the label pattern
    stamped at the footprint's barycentre at level 3 + height class. An object without one
    (no classifier, or a probability under the threshold) has all its pins at its
    height-class level, as the paper maps unlabeled segments. A label that would stick
    out of the trapezoid is moved to the nearest place where it fits whole, because a
    cut label is a different, wrong label to the finger.
    """
    mapper = PinMapper(device, view)
    frame = blank_frame(device)
    active = frame != INACTIVE
    if holes_xz_m is not None and len(holes_xz_m):
        r, c, inside = mapper.pin_index(holes_xz_m)
        hole = np.zeros(frame.shape, dtype=np.uint8)
        hole[r[inside], c[inside]] = 1
        # close the gaps between sparse hole samples far away, where points thin out
        hole = cv2.morphologyEx(hole, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        frame[(hole > 0) & active] = HOLE

    placements: list[Placement] = []
    stamps: list[tuple[SceneObject, Placement, tuple[int, int]]] = []
    for obj, (rc_poly, centre_rc) in zip(objects, _pin_shapes(mapper, objects), strict=True):
        level = LABEL_BASE + _height_level(obj)
        mask = np.zeros(frame.shape, dtype=np.uint8)
        _fill_polygon(mask, rc_poly)
        cr, cc = int(round(centre_rc[0])), int(round(centre_rc[1]))
        on_grid = 0 <= cr < device.rows and 0 <= cc < device.cols
        if on_grid:
            mask[cr, cc] = 1  # a footprint smaller than a pin still shows as one pin
        pins = (mask > 0) & active
        place = Placement(id=obj.id, pin=None, footprint_pins=int(pins.sum()), label_drawn=False)
        placements.append(place)
        if not pins.any():
            place.warnings.append("outside the pin area")
            continue
        if obj.drop:
            frame[pins] = HOLE
        elif obj.semantic_class is None:
            frame[pins] = level
        else:
            frame[pins] = FOOTPRINT
        if not (on_grid and active[cr, cc]):
            # barycentre off the area (object cut by the view's edge): use the visible part's centre
            cr, cc = (int(v) for v in np.rint(np.argwhere(pins).mean(axis=0)))
        place.pin = (cr, cc)
        if obj.semantic_class is not None:
            stamps.append((obj, place, (cr, cc), pins))

    # Labels last, so a neighbour's footprint never covers a label; larger objects first,
    # so when two labels compete for room the smaller object's label is the one moved.
    free = active.copy()
    drawn = np.zeros(frame.shape, dtype=bool)  # pins of the label cells drawn so far
    undrawn: list[tuple[SceneObject, np.ndarray]] = []
    stamps.sort(key=lambda s: -s[1].footprint_pins)
    for obj, place, centre, pins in stamps:
        level = LABEL_BASE + (0 if obj.drop else _height_level(obj))
        stamp = None if label_set is None else label_set.stamp(obj.semantic_class, level, obj.area_class)
        if stamp is None:
            place.warnings.append(f"label set has no label for {str(obj.semantic_class)!r}")
            undrawn.append((obj, pins))
            continue
        where = _place_stamp(free, stamp, centre)
        if where is None:
            place.warnings.append("label does not fit on the pin area")
            undrawn.append((obj, pins))
            continue
        if where != centre:
            place.warnings.append(f"label moved from pin {list(centre)} to {list(where)} to fit the area")
        _apply_stamp(frame, stamp, where)
        h, w = stamp.shape
        r0, c0 = where[0] - h // 2, where[1] - w // 2
        free[max(r0 - 1, 0) : r0 + h + 1, max(c0 - 1, 0) : c0 + w + 1] = False
        drawn[r0 : r0 + h, c0 : c0 + w] = True
        place.pin = where
        place.label_drawn = True
    # An object whose label could not be drawn is shown as an unlabelled one (all its pins
    # at its height-class level): left at the footprint level it would say less than an
    # object without a class. Pins under a drawn label keep that label.
    for obj, pins in undrawn:
        if not obj.drop:
            frame[pins & ~drawn & (frame == FOOTPRINT)] = LABEL_BASE + _height_level(obj)
    return frame, placements


def raw_pins(
    points_ground: np.ndarray,
    device: DeviceSpec,
    height_edges_m: tuple[float, float],
    holes_xz_m: np.ndarray | None = None,
    view: ViewField | None = None,
    min_height_m: float = 0.05,
) -> np.ndarray:
    """The paper's raw mode: the occupied cloud mapped straight onto pin heights.

    Each pin takes the highest occupied point that falls on it, quantised with the same
    height-class edges as the semantic mode (levels 3/4/5); points lower than
    ``min_height_m`` (floor clutter, noise) raise a pin to level 2 only.
    """
    mapper = PinMapper(device, view)
    frame = blank_frame(device)
    active = frame != INACTIVE
    if holes_xz_m is not None and len(holes_xz_m):
        r, c, inside = mapper.pin_index(holes_xz_m)
        frame[r[inside], c[inside]] = np.where(active[r[inside], c[inside]], HOLE, INACTIVE)
    pts = np.asarray(points_ground, dtype=np.float32).reshape(-1, 3)
    if len(pts):
        r, c, inside = mapper.pin_index(pts[:, [0, 2]])
        r, c, y = r[inside], c[inside], pts[inside, 1]
        top = np.full(frame.shape, -np.inf, dtype=np.float32)
        np.maximum.at(top, (r, c), y)
        hit = np.isfinite(top) & active
        level = np.where(
            top < min_height_m, FOOTPRINT, LABEL_BASE + np.digitize(top, np.asarray(height_edges_m))
        )
        frame[hit] = level[hit].astype(np.int8)
    return frame


def device_levels(frame: np.ndarray, device: DeviceSpec) -> np.ndarray:
    """``frame`` (levels -1..5) in ``device``'s own levels.

    Why here and not only when a frame is sent: a pins.npy for the Graphiti that holds a
    level 5 the Graphiti does not have would differ from what its pins show, and every
    consumer (a display driver, the env, a stream deciding whether a change can be felt)
    would have to quantise it again. The mapping is the device package's documented policy
    (:func:`semsynth.tactile.device.fit.quantise`: labels kept above footprints; on a binary
    device labels raised and footprints drawn as outlines)."""
    if device.n_levels >= SOURCE_LEVELS:
        return frame
    return quantise(frame, device.n_levels)

"""Pinhole depth camera and its pose over the floor.

Frames used throughout SemSynth:

* camera frame (OpenCV): x right, y down, z forward along the optical axis;
  a depth image holds z (planar depth), not the range along the ray.
* ground frame: origin on the floor below the camera, x right, y up (height above
  the floor), z forward (horizontal distance).

``Pose`` maps one to the other: ``p_ground = R @ p_cam + (0, height, 0)`` with
``R = Rx(pitch) @ Rz(roll) @ diag(1, -1, 1)``. The flip turns image-down into up;
``roll`` turns the image about the optical axis (positive = the camera's right side
dips, the horizon tilts up to the right in the image); ``pitch`` is positive when the
camera looks down. The ground frame's yaw follows the camera: z is the optical axis
projected on the floor.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from semsynth.errors import InputError
from semsynth.io.yamlio import read_yaml

# Intrinsics of the Kinect v1 that recorded ../shared/data/real (the authors' values,
# see that folder's README); 640 x 480 is the sensor's depth resolution.
KINECT1 = dict(
    fx=582.62448167737955,
    fy=582.69103270988637,
    cx=313.04475870804731,
    cy=238.44389626620386,
    width=640,
    height=480,
)

# Each preset is a sensor's typical values, not one unit's calibration (units differ by
# 1-3 % in focal length); pass a YAML file for a calibrated camera.
PRESETS: dict[str, dict] = {
    "kinect1": KINECT1,
    # Kinect v2 (Xbox One) time-of-flight depth, 512 x 424: the factory IR intrinsics that
    # libfreenect2 reads off a device (Freenect2Device::IrCameraParams, widely quoted as
    # 365.456 / 365.456 / 254.878 / 205.395); the stair-study units of
    # ../shared/data/real/kv2_stairs_0000 read 366.4-371.7, cx 243-257, cy 204-209.
    "kinect2": dict(fx=365.456, fy=365.456, cx=254.878, cy=205.395, width=512, height=424),
    # Intel RealSense D435 depth at 640 x 480: Intel's datasheet gives the depth field of view
    # as 87 x 58 degrees (16:9 modes); the 4:3 640 x 480 mode is a crop whose rs-enumerate-devices
    # readouts sit at fx = fy ~ 383-386 px, principal point near the centre (assumed 320, 240).
    "realsense_d435": dict(fx=384.0, fy=384.0, cx=320.0, cy=240.0, width=640, height=480),
    # TUM RGB-D benchmark: its recommended default for registered depth (file formats page:
    # fx = fy = 525, cx = 319.5, cy = 239.5; per-sequence calibrations fr1/fr2/fr3 differ by 2 %).
    "tum": dict(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480),
    # NYU Depth v2: depth registered to the colour camera, so the RGB intrinsics of the
    # toolbox's camera_params.m (fx_rgb 518.858, fy_rgb 519.470, cx_rgb 325.582, cy_rgb 253.736).
    "nyu": dict(fx=518.85790117450188, fy=519.46961112127485, cx=325.58244941119034,
                cy=253.73616633400465, width=640, height=480),
    # SUN RGB-D, its Kinect v2 subset (730 x 530, depth registered to colour): the intrinsics
    # in its kv2 calib files, 529.5 / 529.5 / 365 / 265 in MATLAB's 1-based pixels -> 364, 264.
    "sunrgbd_kv2": dict(fx=529.5, fy=529.5, cx=364.0, cy=264.0, width=730, height=530),
}


@dataclass(frozen=True)
class Camera:
    """Pinhole intrinsics in pixels plus the image size they belong to."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    name: str = "custom"

    def __post_init__(self) -> None:
        for key in ("fx", "fy"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"camera {key} must be a positive number, got {value!r}")
        for key in ("cx", "cy"):
            if not math.isfinite(getattr(self, key)):
                raise InputError(f"camera {key} must be finite")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise InputError(f"camera size must be positive, got {self.width} x {self.height}")

    @classmethod
    def preset(cls, name: str) -> Camera:
        if name not in PRESETS:
            raise InputError(f"unknown camera preset {name!r} (known: {', '.join(sorted(PRESETS))})")
        return cls(**PRESETS[name], name=name)

    @classmethod
    def from_yaml(cls, path: str | Path) -> Camera:
        """Read ``fx, fy, cx, cy, width, height`` from a YAML mapping."""
        path = Path(path)
        data, _ = read_yaml(path, "camera file")
        if not isinstance(data, dict):
            raise InputError("camera YAML must be a mapping with fx, fy, cx, cy, width, height", path)
        missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height") if k not in data]
        if missing:
            raise InputError(f"camera YAML lacks {', '.join(missing)}", path)
        try:
            return cls(
                fx=float(data["fx"]),
                fy=float(data["fy"]),
                cx=float(data["cx"]),
                cy=float(data["cy"]),
                width=int(data["width"]),
                height=int(data["height"]),
                name=str(data.get("name", path.stem)),
            )
        except (TypeError, ValueError) as exc:
            raise InputError(f"bad camera value: {exc}", path) from None

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2 * math.atan2(self.width / 2, self.fx))

    @property
    def tan_half_hfov(self) -> float:
        """tan of half the horizontal view angle (image half-width over the focal length).

        The pin mapping sizes the floor's view field with it (paper: the view field's width
        ``d`` at the near limit ``l`` is ``2 l tan``)."""
        return self.width / (2.0 * self.fx)

    def rays(self) -> np.ndarray:
        """(H, W, 3) float32 ray directions with z = 1: multiply by depth to get points."""
        u = (np.arange(self.width, dtype=np.float32) - self.cx) / self.fx
        v = (np.arange(self.height, dtype=np.float32) - self.cy) / self.fy
        rays = np.empty((self.height, self.width, 3), dtype=np.float32)
        rays[..., 0] = u[None, :]
        rays[..., 1] = v[:, None]
        rays[..., 2] = 1.0
        return rays

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """(H, W) depth in metres -> (H, W, 3) camera-frame points (NaN where depth is NaN)."""
        if depth.shape != (self.height, self.width):
            raise InputError(
                f"depth is {depth.shape[1]} x {depth.shape[0]} but the camera is {self.width} x {self.height}"
            )
        depth = np.ascontiguousarray(depth, dtype=np.float32)  # cv2.merge reads planes
        u = (np.arange(self.width, dtype=np.float32) - np.float32(self.cx)) / np.float32(self.fx)
        v = (np.arange(self.height, dtype=np.float32) - np.float32(self.cy)) / np.float32(self.fy)
        # each channel as a contiguous plane, interleaved by one cv2.merge: ~4x faster than
        # broadcasting rays * depth[..., None], and 0.33 against 0.45 ms for writing the
        # strided channels in place (640 x 480, measured here); the same products
        return cv2.merge([depth * u[None, :], depth * v[:, None], depth])

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(N, 3) camera-frame points -> (N, 2) pixel coordinates (u, v)."""
        z = points_cam[:, 2]
        return np.stack(
            [self.fx * points_cam[:, 0] / z + self.cx, self.fy * points_cam[:, 1] / z + self.cy], axis=1
        )

    def to_dict(self) -> dict:
        return asdict(self)


def resolve_camera(camera: str | Path | Camera) -> Camera:
    """A Camera from a preset name, a YAML path or a Camera."""
    if isinstance(camera, Camera):
        return camera
    text = str(camera)
    if text in PRESETS:
        return Camera.preset(text)
    path = Path(text)
    if path.suffix.lower() in (".yaml", ".yml") or path.exists():
        return Camera.from_yaml(path)
    raise InputError(f"unknown camera preset {text!r} (known: {', '.join(sorted(PRESETS))}, or a YAML file)")


_FLIP = np.diag([1.0, -1.0, 1.0])


@dataclass(frozen=True)
class Pose:
    """Camera height above the floor (m) and its tilt (degrees); see the module docstring."""

    height_m: float
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    def rotation(self) -> np.ndarray:
        """3 x 3 rotation taking camera-frame vectors to ground-frame vectors."""
        p, r = math.radians(self.pitch_deg), math.radians(self.roll_deg)
        rx = np.array([[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]])
        rz = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
        return rx @ rz @ _FLIP

    def to_ground(self, points_cam: np.ndarray) -> np.ndarray:
        """Camera-frame points (..., 3) -> ground-frame points (..., 3), float32.

        One cv2.transform pass with the rotation and the camera height as a 3 x 4 matrix:
        0.21 against 1.17 ms for numpy's ``@ rot.T`` and the shift of a 640 x 480 cloud
        (measured here, one thread). Each coordinate is the same sum of three products in
        float32, rounded differently in the last bit for about a third of them (BLAS fuses
        the multiply-adds; up to 2.4e-7 m on the real Kinect frame); NaN stays NaN."""
        pts = np.ascontiguousarray(points_cam, dtype=np.float32)
        if pts.size == 0:
            return pts.copy()
        m = np.zeros((3, 4), dtype=np.float32)
        m[:, :3] = self.rotation()
        m[1, 3] = self.height_m
        return cv2.transform(pts.reshape(-1, 1, 3), m).reshape(pts.shape)

    def to_camera(self, points_ground: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`to_ground`."""
        shifted = points_ground.astype(np.float64, copy=True)
        shifted[..., 1] -= self.height_m
        return shifted @ self.rotation()

    def floor_plane_cam(self) -> np.ndarray:
        """The floor as (a, b, c, d) in the camera frame, unit normal pointing up."""
        up_cam = self.rotation().T @ np.array([0.0, 1.0, 0.0])
        # camera centre is height_m above the floor: n . 0 + d = height  ->  d = height
        return np.array([*up_cam, self.height_m])

    @classmethod
    def from_floor_plane(cls, plane: np.ndarray) -> Pose:
        """Pose from a camera-frame floor plane n . p + d = 0 (n unit, pointing up to the camera).

        The signed distance of the camera centre above the plane is d; pitch and roll
        are read off the up vector expressed in the camera frame.
        """
        n = np.asarray(plane[:3], dtype=float)
        norm = np.linalg.norm(n)
        n, d = n / norm, float(plane[3]) / norm
        if d < 0:
            n, d = -n, -d
        # up_cam = Rz(r)^T-ish: solve from  up_cam = FLIP @ Rz(-r) @ Rx(-p) @ (0,1,0)
        # Rx(-p) @ (0,1,0) = (0, cos p, -sin p); Rz(-r) rotates x-y; FLIP negates y.
        sin_p = -n[2]
        p = math.asin(max(-1.0, min(1.0, sin_p)))
        # after Rz(-r): (cos p * sin r, cos p * cos r, -sin p); after FLIP: y negated
        r = math.atan2(n[0], -n[1])
        return cls(height_m=float(d), pitch_deg=math.degrees(p), roll_deg=math.degrees(r))

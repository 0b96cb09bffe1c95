"""Reading depth frames and checking them at the door.

Two on-disk forms are accepted (project convention): a 16-bit PNG with 0 = no reading, in
millimetres by default (what Kinect tools write) or in 1 / ``depth_scale`` metres (TUM RGB-D
stores 5000 units per metre), or a ``.npy`` array of float metres with 0 or NaN = no
reading. Everything downstream sees float32 metres with NaN for no reading.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from semsynth.errors import InputError

if TYPE_CHECKING:  # type-only: io is the bottom layer and imports no stage
    from semsynth.perception.camera import Camera

# Beyond 10 m no structured-light or ToF indoor camera returns data (Kinect v1 ~4.5 m,
# Azure Kinect ~5.5 m, RealSense D435 ~10 m): a larger value means wrong units.
MAX_PLAUSIBLE_DEPTH_M = 20.0
# Largest depth image accepted (pixels), checked in the PNG header before decoding: 4096 x
# 4096, twice a 4K frame; depth sensors give at most ~1 Mpx (Azure Kinect 1024 x 1024,
# RealSense D455 1280 x 720). A header claiming more is corrupt or hostile, and decoding it
# would allocate gigabytes.
MAX_PIXELS = 4096 * 4096
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# 16-bit PNG units per metre by default: millimetres (OpenNI, libfreenect, Kinect SDK, RealSense z16)
DEFAULT_DEPTH_SCALE = 1000.0


def check_depth_scale(depth_scale: float) -> float:
    """The PNG units per metre as a float; InputError unless positive and finite."""
    try:
        value = float(depth_scale)
    except (TypeError, ValueError):
        raise InputError(f"depth scale must be a number of PNG units per metre, got {depth_scale!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"depth scale must be a positive number of PNG units per metre, got {depth_scale!r}")
    return value


def read_depth_file(path: str | Path, depth_scale: float = DEFAULT_DEPTH_SCALE) -> np.ndarray:
    """Read a depth file into float32 metres (NaN = no reading); raise InputError if unusable.

    ``depth_scale``: a PNG's units per metre (1000 = millimetres, 5000 for TUM RGB-D);
    ``.npy`` files are in metres and ignore it."""
    depth_scale = check_depth_scale(depth_scale)
    path = Path(path)
    if not path.exists():
        raise InputError("file not found", path)
    if path.is_dir():
        raise InputError("is a folder, not a depth file", path)
    suffix = path.suffix.lower()
    if suffix == ".npy":
        return _read_npy(path)
    return _read_png(path, depth_scale)


def _read_npy(path: Path) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise InputError(f"not a readable .npy array ({type(exc).__name__})", path) from None
    if arr.ndim != 2:
        raise InputError(f"depth array must be 2-D (H x W), got shape {arr.shape}", path)
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise InputError(f"depth array must be real numbers, got dtype {arr.dtype}", path)
    depth = arr.astype(np.float32)
    if np.isinf(depth).any():
        raise InputError("depth array holds inf values", path)
    if np.isnan(depth).any() and np.issubdtype(arr.dtype, np.floating):
        raise InputError("depth array holds NaN values (use 0 for no reading)", path)
    if (depth < 0).any():
        raise InputError("depth array holds negative values", path)
    return _finish(depth, path)


def _read_png(path: Path, depth_scale: float = DEFAULT_DEPTH_SCALE) -> np.ndarray:
    import cv2

    data = np.fromfile(path, dtype=np.uint8)
    head = data[:24].tobytes()
    if head[:8] == _PNG_SIGNATURE and head[12:16] == b"IHDR":
        width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
        if width * height > MAX_PIXELS:
            raise InputError(
                f"PNG header claims {width} x {height} pixels, more than any depth camera gives "
                f"(at most {MAX_PIXELS:,} accepted): a corrupt file?", path)
    try:
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    except cv2.error as exc:  # a damaged image cv2 refuses while decoding
        raise InputError(f"not a readable image ({str(exc).strip().splitlines()[-1]})", path) from None
    if img is None:
        raise InputError("not an image (expected a 16-bit depth PNG in millimetres or a .npy file)", path)
    if img.ndim != 2:
        raise InputError(
            f"depth PNG must have one channel, this one has {img.shape[2]} (a colour image?)", path
        )
    if img.dtype != np.uint16:
        raise InputError(
            f"depth PNG must be 16-bit millimetres, this one is {img.dtype} ({img.dtype.itemsize * 8}-bit)",
            path,
        )
    return _finish(img.astype(np.float32) / np.float32(depth_scale), path)


def _finish(depth_m: np.ndarray, source: str | Path | None, top: float | None = None) -> np.ndarray:
    """Zero is no reading (NaN); refuse a frame without a reading or beyond any sensor's
    range. ``top``: the frame's largest value, NaN-skipping, when the caller has it (an
    array's check takes it: one pass less over the frame, ~0.1 ms of VGA here)."""
    depth_m = depth_m.astype(np.float32, copy=False)
    depth_m[depth_m == 0] = np.nan
    if top is None:
        # the callers refused inf: the largest reading, NaN-skipping, is NaN only where
        # there is none (one pass for np.isfinite(...).any() and np.nanmax's two)
        top = float(np.fmax.reduce(depth_m, axis=None, initial=np.nan))
    elif not top > 0:  # no value above zero (the callers refused negatives): no reading
        top = math.nan
    if math.isnan(top):
        raise InputError("depth frame has no valid reading (all zero)", source)
    if top > MAX_PLAUSIBLE_DEPTH_M:
        raise InputError(
            f"depth values up to {top:.1f} m: expected metres in .npy and millimetres in PNG "
            "(or give the PNG's units per metre as the depth scale, 5000 for TUM)",
            source,
        )
    return depth_m


def load_depth(
    depth: str | Path | np.ndarray,
    camera: Camera | None = None,
    name: str = "depth",
    depth_scale: float = DEFAULT_DEPTH_SCALE,
) -> np.ndarray:
    """A validated float32 depth image in metres (NaN = no reading) from a path or an array.

    Arrays follow the .npy rules (metres, 0 or NaN = no reading; inf and negatives are
    refused). ``depth_scale`` is a 16-bit PNG's units per metre (default millimetres).
    If ``camera`` is given the size must match its intrinsics.
    """
    source: str | Path
    if isinstance(depth, (str, Path)):
        source = depth
        out = read_depth_file(depth, depth_scale)
    else:
        source = name
        arr = np.asarray(depth)
        if arr.ndim != 2:
            raise InputError(f"depth array must be 2-D (H x W), got shape {arr.shape}", source)
        if not np.issubdtype(arr.dtype, np.number):
            raise InputError(f"depth array must be numeric, got dtype {arr.dtype}", source)
        out = arr.astype(np.float32, copy=True)
        # the least and largest values, NaN-skipping: inf is one of them where there is any
        lo = float(np.fmin.reduce(out, axis=None, initial=np.nan))  # NaN when there is none
        hi = float(np.fmax.reduce(out, axis=None, initial=np.nan))
        if math.isinf(lo) or math.isinf(hi):
            raise InputError("depth array holds inf values", source)
        if lo < 0:
            raise InputError("depth array holds negative values", source)
        out = _finish(out, source, top=hi)
    if camera is not None and out.shape != (camera.height, camera.width):
        raise InputError(
            f"frame is {out.shape[1]} x {out.shape[0]} but camera {camera.name!r} is {camera.width} x {camera.height}",
            source,
        )
    return out

"""Shared test set-up: headless pygame, one thread, and the path to ../shared."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import pytest  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared"
REAL_DEPTH = SHARED / "data" / "real" / "kinect_chair_depth.png"


@pytest.fixture(scope="session")
def real_depth_path() -> Path:
    """The real Kinect v1 frame from ../shared (tests may read it, the product may not)."""
    if not REAL_DEPTH.exists():
        pytest.skip(f"real frame not found at {REAL_DEPTH}")
    return REAL_DEPTH

"""Shared test set-up: headless pygame, one thread, and the path to ../shared."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import pytest  # noqa: E402

# ../shared beside the clone (CI has it there); SEMSYNTH_SHARED points elsewhere (a git
# worktree lives one level deeper than a clone).
SHARED = Path(os.environ.get("SEMSYNTH_SHARED") or Path(__file__).resolve().parents[2] / "shared")
REAL_DEPTH = SHARED / "data" / "real" / "kinect_chair_depth.png"


BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def benchmark_module(name: str) -> ModuleType:
    """benchmarks/NAME.py as a module (the scripts are not a package; no sys.path change).
    Registered in sys.modules first, as importlib's recipe says, so its dataclasses resolve."""
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def in_ci() -> bool:
    """True on the CI machine (CI=true, as .ci/run and the usual CI services set it)."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def skip_or_fail_without(path: Path) -> None:
    """Skip a real-data test when ``path`` is missing, but fail in CI, where ../shared is
    there: a real-frame test must never skip silently where it is meant to run."""
    if path.exists():
        return
    if in_ci():
        pytest.fail(f"CI=true but the real data is missing: {path} (clone ../shared beside the repo)")
    pytest.skip(f"real data not found at {path} (set SEMSYNTH_SHARED or clone ../shared beside the repo)")


@pytest.fixture(scope="session")
def real_depth_path() -> Path:
    """The real Kinect v1 frame from ../shared (tests may read it, the product may not)."""
    skip_or_fail_without(REAL_DEPTH)
    return REAL_DEPTH

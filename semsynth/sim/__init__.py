"""Synthetic depth frames of procedural indoor scenes with exact ground truth.

``make_scene`` builds a scene in the ground frame, ``render`` ray-casts it through a camera
at a pose (Embree via trimesh) with an optional sensor model (Kinect v1, Kinect v2, RealSense D435), and returns the
depth together with ground, hole and instance masks and per-object truth. ``demo_scene``
is the fixed scene of ``semsynth demo``.
"""

from semsynth.sim.noise import SENSORS, KinectNoise, KinectV2Noise, RealSenseNoise, sensor_noise
from semsynth.sim.raycast import raycast_depth
from semsynth.sim.scene import (
    DEMO_POSE,
    SCENE_KINDS,
    ObjectTruth,
    PlacedMesh,
    RenderedFrame,
    SceneSpec,
    demo_scene,
    make_scene,
    render,
    render_worn,
)

__all__ = [
    "DEMO_POSE", "SCENE_KINDS", "SENSORS", "KinectNoise", "KinectV2Noise", "ObjectTruth", "PlacedMesh",
    "RealSenseNoise", "RenderedFrame", "SceneSpec", "demo_scene", "make_scene", "raycast_depth", "render",
    "render_worn", "sensor_noise",
]

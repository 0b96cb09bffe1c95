"""``semsynth synthesize DEPTH... --out DIR``: depth frames to pin frames."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from semsynth.errors import InputError


def add_pipeline_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--camera",
        default="kinect1",
        help="camera preset (kinect1, kinect2, realsense_d435, tum, nyu, sunrgbd_kv2) "
        "or a YAML file with fx, fy, cx, cy, width, height",
    )
    p.add_argument(
        "--depth-scale",
        type=float,
        default=1000.0,
        help="16-bit PNG depth units per metre (default 1000 = millimetres; TUM RGB-D: 5000)",
    )
    p.add_argument("--pitch", type=float,
                   help="known camera pitch in degrees, positive = looking down (IMU; with --roll)")
    p.add_argument("--roll", type=float, help="known camera roll in degrees (IMU)")
    p.add_argument("--camera-height", type=float,
                   help="known camera height above the floor in metres (pitch and roll are estimated "
                   "unless --pitch and --roll are given too)")
    p.add_argument("--device", default="basisr", help="pin-display preset or YAML file (default: basisr)")
    p.add_argument("--labels", default="zatout2021", help="label set name or file (default: zatout2021)")
    p.add_argument("--segmentation", choices=("fast", "dbscan"), default="fast")
    p.add_argument("--ground", choices=("dcgd", "ransac"), default="dcgd")
    p.add_argument("--mode", choices=("semantic", "raw"), default="semantic")
    p.add_argument("--no-classify", action="store_true", help="map segments by geometry only")
    p.add_argument("--fusion", action="store_true",
                   help="put the fusion head on the classifier (network + segment geometry, an 'other' answer; "
                   "docs/MODEL_CARD.md)")
    p.add_argument("--weights", type=Path,
                   help="classifier weights or a `semsynth train` checkpoint instead of the shipped ones "
                   "(with --fusion, the head file beside them)")
    p.add_argument("--threshold", type=float,
                   help="probability a label must reach to be drawn (default: the weights' calibrated one, else "
                   "the paper's 0.85; what each promises: docs/MODEL_CARD.md, 'Calibration')")


def pipeline_kwargs(args: argparse.Namespace) -> dict:
    from semsynth.perception.camera import Pose

    # What is not given is estimated from the floor (NaN in the Pose, see detect_ground):
    # height alone -> pitch and roll estimated; pitch and roll alone (an IMU) -> height.
    pose = None
    if (args.pitch is None) != (args.roll is None):
        raise InputError("--pitch and --roll go together (an IMU gives both); give both or neither")
    if args.camera_height is not None and not 0.05 < args.camera_height < 5.0:
        raise InputError(f"--camera-height {args.camera_height} m is outside 0.05-5 m")
    if args.pitch is not None or args.camera_height is not None:
        nan = float("nan")
        pose = Pose(
            nan if args.camera_height is None else args.camera_height,
            nan if args.pitch is None else args.pitch,
            nan if args.roll is None else args.roll,
        )
    fusion = bool(getattr(args, "fusion", False))
    classifier = None if args.no_classify else ("fusion" if fusion else "default")
    if getattr(args, "weights", None) is not None and not args.no_classify:
        from semsynth.learning.classify import load

        classifier = load(args.weights, fusion=fusion or None)  # a bad file: InputError naming it
    return dict(
        camera=args.camera,
        device=args.device,
        labels=args.labels,
        ground=args.ground,
        segmentation=args.segmentation,
        mode=args.mode,
        pose=pose,
        classifier=classifier,
        prob_threshold=getattr(args, "threshold", None),
        depth_scale=args.depth_scale,
    )


def synthesize_files(
    inputs: list[str | Path], out: str | Path, progress: bool = True, **kwargs
) -> list[dict]:
    """Run the pipeline on every input (models loaded once) and write DIR/<stem>/...

    Returns one record per input: its outputs and scene. Inputs are checked before any
    work starts, so a typo in the tenth file does not leave nine folders behind.
    """
    from tqdm import tqdm

    from semsynth.io.fileio import ensure_dir
    from semsynth.io.outputs import write_outputs
    from semsynth.pipeline import Pipeline

    paths = [Path(p) for p in inputs]
    for p in paths:
        if not p.exists():
            raise InputError("file not found", p)
    stems = [p.stem for p in paths]
    if len(set(stems)) != len(stems):
        raise InputError("two inputs share a file name; their outputs would overwrite each other", out)
    out = ensure_dir(out)
    pipe = Pipeline(**kwargs)
    records = []
    for p in tqdm(
        paths, desc="synthesize", unit="frame", disable=not progress or len(paths) < 2, file=sys.stderr
    ):
        result = pipe.run(p, name=str(p))
        files = write_outputs(result, out / p.stem)
        records.append({"input": str(p), "outputs": files, "scene": result.scene})
    return records


def run(args: argparse.Namespace) -> int:
    from semsynth.cli import emit_json
    from semsynth.tactile.hardware import open_display
    from semsynth.tactile.hardware.session import fit_summary, show_synthesis

    kwargs = pipeline_kwargs(args)
    display = open_display(args)  # before the work: a missing display fails at once
    try:
        records = synthesize_files(args.depth, args.out, progress=not args.json, **kwargs)
        for r in records if display else ():
            r["display"] = show_synthesis(display, r, args.device, label_set=kwargs["labels"])
    finally:
        if display:
            display.close()
    if args.json:
        emit_json(records)
    else:
        for r in records:
            segs = r["scene"]["segments"]
            names = ", ".join(s["label"] or "unlabeled" for s in segs) or "no objects"
            print(f"{r['input']}: {len(segs)} segments ({names}) -> {Path(r['outputs']['pins.npy']).parent}")
            if "display" in r:
                d = r["display"]
                print(f"  {d['display']}: shown in {d['shown']['done_s']:.2f} s ({len(d['shown']['packets'])} "
                      f"packets acknowledged); fit: {fit_summary(d['fit'])}")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "synthesize",
        help="turn depth frames into tactile pin frames",
        description="For each depth frame (16-bit PNG in mm, or in --depth-scale units per metre, or .npy in metres) write "
        "DIR/<stem>/pins.npy, pins.png, ground.png, segments.png (16-bit: 0 = none, k + 1 = "
        "segment k) and scene.json.",
    )
    p.add_argument("depth", nargs="+", help="depth files")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--json", action="store_true", help="print machine-readable results")
    add_pipeline_options(p)
    from semsynth.tactile.hardware import add_display_option

    add_display_option(p)
    p.set_defaults(func=run)

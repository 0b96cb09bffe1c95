"""The console script: exit codes and one-line errors, never a traceback."""

import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from semsynth.cli import main


def _png_header(width: int, height: int, bit_depth: int = 16) -> bytes:
    """A grey PNG whose header claims ``width`` x ``height`` pixels, with one tiny IDAT."""
    import struct
    import zlib

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def _run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture()
def frames(tmp_path):
    good = tmp_path / "good.png"
    depth = np.full((480, 640), 2000, np.uint16)
    cv2.imwrite(str(good), depth)
    bad = {
        "missing.png": None,
        "text.png": b"not an image at all",
        "eight.png": np.full((480, 640), 50, np.uint8),
        "colour.png": np.full((480, 640, 3), 50, np.uint8),
        "small.png": np.full((240, 320), 2000, np.uint16),
        "zero.png": np.zeros((480, 640), np.uint16),
        "huge.png": _png_header(60_000, 60_000),  # a header claiming 3.6 G pixels
    }
    paths = {}
    for name, content in bad.items():
        p = tmp_path / name
        if isinstance(content, bytes):
            p.write_bytes(content)
        elif content is not None:
            cv2.imwrite(str(p), content)
        paths[name] = p
    for name, value in {"nan.npy": np.nan, "inf.npy": np.inf, "neg.npy": -1.0}.items():
        arr = np.full((480, 640), 2.0, np.float32)
        arr[3, 3] = value
        np.save(tmp_path / name, arr)
        paths[name] = tmp_path / name
    return good, paths


@pytest.mark.parametrize(
    "name",
    [
        "missing.png",
        "text.png",
        "eight.png",
        "colour.png",
        "small.png",
        "zero.png",
        "huge.png",
        "nan.npy",
        "inf.npy",
        "neg.npy",
    ],
)
def test_bad_depth_files_exit_2_with_one_line(frames, tmp_path, capsys, name):
    _, paths = frames
    code, out, err = _run(
        ["synthesize", str(paths[name]), "--out", str(tmp_path / "o"), "--no-classify"], capsys
    )
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and name in err and "Traceback" not in err


def test_bad_camera_and_output_folder(frames, tmp_path, capsys):
    good, _ = frames
    (tmp_path / "cam.yaml").write_text("fx: [1,\n")
    for argv in (
        ["--camera", str(tmp_path / "cam.yaml")],
        ["--camera", "nosuchcam"],
    ):
        code, _, err = _run(
            ["synthesize", str(good), "--out", str(tmp_path / "o"), "--no-classify", *argv], capsys
        )
        assert code == 2 and len(err.strip().splitlines()) == 1
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = _run(["synthesize", str(good), "--out", str(blocker / "sub"), "--no-classify"], capsys)
    assert code == 2 and "file" in err
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        code, _, err = _run(["synthesize", str(good), "--out", str(ro), "--no-classify"], capsys)
        assert code == 2


def test_synthesize_json_output(frames, tmp_path, capsys):
    good, _ = frames
    code, out, _ = _run(
        ["synthesize", str(good), "--out", str(tmp_path / "o"), "--no-classify", "--json"], capsys
    )
    assert code == 0
    (record,) = json.loads(out)
    assert record["scene"]["schema_version"] == 1 and (tmp_path / "o" / "good" / "pins.npy").exists()


def test_synthesize_weights_and_threshold(frames, tmp_path, capsys):
    """--weights loads another classifier file, --threshold sets what a label must reach;
    scene.json records the threshold; a missing weights file or a threshold outside [0, 1]
    is one line on stderr and exit code 2."""
    from semsynth.learning.classify import DEFAULT_WEIGHTS

    good, _ = frames
    code, out, _ = _run(["synthesize", str(good), "--out", str(tmp_path / "o"), "--weights", str(DEFAULT_WEIGHTS),
                         "--threshold", "0.95", "--json"], capsys)
    assert code == 0
    (record,) = json.loads(out)
    assert record["scene"]["prob_threshold"] == 0.95
    code, _, err = _run(["synthesize", str(good), "--out", str(tmp_path / "p"), "--weights",
                         str(tmp_path / "nope.pt")], capsys)
    assert code == 2 and "nope.pt" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p" / "good").exists()
    code, _, err = _run(["synthesize", str(good), "--out", str(tmp_path / "q"), "--threshold", "1.5"], capsys)
    assert code == 2 and "threshold" in err and len(err.strip().splitlines()) == 1


def test_library_warnings_reach_stderr_and_leave_json_stdout_clean(frames, tmp_path, capsys):
    # the flat wall of good.png has no floor: the pipeline logs why, the CLI shows it on stderr
    good, _ = frames
    code, out, err = _run(
        ["synthesize", str(good), "--out", str(tmp_path / "o"), "--no-classify", "--json"], capsys
    )
    assert code == 0
    (record,) = json.loads(out)  # stdout is the JSON and nothing else
    warnings = record["scene"]["warnings"]
    assert warnings and any("no ground" in w for w in warnings)
    lines = err.strip().splitlines()
    assert lines == [f"semsynth: warning: {good}: {w}" for w in warnings]


def test_existing_outputs_survive_a_failed_run(frames, tmp_path, capsys):
    good, paths = frames
    out = tmp_path / "o"
    assert _run(["synthesize", str(good), "--out", str(out), "--no-classify"], capsys)[0] == 0
    before = (out / "good" / "pins.npy").read_bytes()
    assert _run(["synthesize", str(good), str(paths["missing.png"]), "--out", str(out)], capsys)[0] == 2
    assert (out / "good" / "pins.npy").read_bytes() == before


def test_console_script_runs_as_module():
    proc = subprocess.run(
        [sys.executable, "-m", "semsynth", "--help"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and "synthesize" in proc.stdout

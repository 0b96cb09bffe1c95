"""The ``semsynth`` console script: a thin argparse layer over the Python API.

Every subcommand lives in ``semsynth.commands.<name>``; this module only builds the
parser and turns :class:`~semsynth.errors.InputError` (and unreadable files) into one
line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
from collections.abc import Sequence
from typing import Any

from semsynth import __version__
from semsynth.errors import InputError

# Subcommand modules under semsynth.commands, in --help order.
COMMANDS: tuple[str, ...] = (
    "demo",
    "synthesize",
    "stream",
    "labels",
    "legibility",
    "psychophysics",
    "study",
    "explore",
    "classify",
    "train",
    "display",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="semsynth",
        description="Depth frames to tactile pin scenes, and a simulator to measure how they read by touch.",
    )
    parser.add_argument("--version", action="version", version=f"semsynth {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"semsynth.commands.{name}").register(sub)
    return parser


class _StderrHandler(logging.Handler):
    """``semsynth: warning: ...`` lines on the current ``sys.stderr`` (looked up per record,
    so a caller that swaps stderr, as pytest does, still gets them)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(f"semsynth: {record.levelname.lower()}: {self.format(record)}\n")
        except Exception:  # logging's contract: a failing handler reports, never raises
            self.handleError(record)


def configure_logging(level: int = logging.WARNING) -> None:
    """Show the library's log records (``logging.getLogger("semsynth...")``) on stderr.

    The library only logs; an application decides where records go. The console script is
    such an application: warnings (no ground found, a label moved to fit) reach the user on
    stderr, never on stdout, so ``--json`` output stays machine-readable. Idempotent."""
    log = logging.getLogger("semsynth")
    log.setLevel(level if log.level == logging.NOTSET else min(level, log.level))
    if not any(isinstance(h, _StderrHandler) for h in log.handlers):
        log.addHandler(_StderrHandler())


def emit_json(obj: Any) -> None:
    """Print machine-readable results (the ``--json`` flag of every subcommand)."""
    from semsynth.io.fileio import json_default

    sys.stdout.write(json.dumps(obj, indent=2, default=json_default) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging()
    from semsynth.pipeline import keep_freed_memory

    keep_freed_memory()  # the commands run frames in a loop: reuse the last frame's pages
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"semsynth {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"semsynth {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

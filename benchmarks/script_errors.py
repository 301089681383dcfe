"""What every benchmark script does with bad options: the library's clear errors printed as one
line (its field and message, exit status 2, as the ``safety-monitor`` command does) instead of a
traceback, and argparse types that refuse counts and durations of zero or less by name."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from robots.errors import SafetyMonitorError
from safety_monitor.arguments import int_at_least


def run_main(main: Callable[[], object]) -> None:
    """Call ``main``; a :class:`SafetyMonitorError` ends the script with its message and status 2."""
    try:
        main()
    except SafetyMonitorError as exc:
        field = f" ({exc.field})" if getattr(exc, "field", None) else ""
        print(f"{Path(sys.argv[0]).name}: error{field}: {exc}", file=sys.stderr)
        sys.exit(2)


positive_int = int_at_least(1)  # an argparse type: a whole number of at least 1
non_negative_int = int_at_least(0)  # a seed: NumPy refused -1 with a traceback


def checkout(text: str) -> Path:
    """An argparse type: the folder of an older checkout of this project (``git worktree add``),
    one with its own ``robots/`` and ``benchmarks/`` (a missing one ended in a FileNotFoundError)."""
    path = Path(text)
    if not ((path / "robots").is_dir() and (path / "benchmarks").is_dir()):
        raise argparse.ArgumentTypeError(f"{text} is not a checkout of this project (no robots/ and benchmarks/ there)")
    return path


def positive_float(text: str) -> float:
    """An argparse type: a finite number above 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number above 0, got {text}")
    return value

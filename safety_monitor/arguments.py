"""argparse types shared by the ``safety-monitor`` command and the benchmark scripts."""

from __future__ import annotations

import argparse
from collections.abc import Callable


def int_at_least(least: int) -> Callable[[str], int]:
    """An argparse type: a whole number of at least ``least`` (a count of 0 never read as "all",
    a negative seed refused here rather than by NumPy's generator)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"must be at least {least}, got {value}")
        return value

    return parse

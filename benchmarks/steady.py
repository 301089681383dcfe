"""The control ticks a benchmark's percentiles count: those after the start's transient.

The first tick is the solver's cold start (OSQP: about 170 iterations), and the next few still
settle the contact forces of the reset (OSQP's ticks 1-5 took 706-1187 us against a p50 near
200 us, the 2nd to 12th slowest of 1500: inside the p99). Every script leaves out the same
first :data:`WARMUP_TICKS` and says so.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robots.errors import SafetyMonitorError

WARMUP_TICKS = 10
WARMUP_NOTE = f"the first {WARMUP_TICKS} ticks (the start) left out"


# Fewer ticks than this after the warm-up make no percentile worth printing.
MIN_TICKS = 10


def steady(ticks: Sequence[float] | np.ndarray) -> np.ndarray:
    """``ticks`` without the first :data:`WARMUP_TICKS`; a run too short to leave
    :data:`MIN_TICKS` after them is refused (an empty array's percentile was a traceback)."""
    kept = np.asarray(ticks, dtype=float)[WARMUP_TICKS:]
    if len(kept) < MIN_TICKS:
        raise SafetyMonitorError(
            f"{len(ticks)} ticks: too short a run for {MIN_TICKS} after the first {WARMUP_TICKS} (give more --seconds)",
            "seconds",
        )
    return kept

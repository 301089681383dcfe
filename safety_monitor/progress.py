"""Progress bars (tqdm) for the long commands: generate, thresholds, fallbacks, train.

A bar draws on stderr only when stderr is a terminal (a log file or CI gets none) and the caller
has not asked for quiet; the result of a command never depends on it.
"""

from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(total: int, desc: str, unit: str, enabled: bool = True, initial: int = 0) -> tqdm:
    """A bar of ``total`` ``unit``s, starting at ``initial`` (work already done, e.g. a resumed
    dataset's shards); drawn when ``enabled`` and stderr is a terminal."""
    return tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        disable=None if enabled else True,  # None: tqdm draws on a terminal only
        dynamic_ncols=True,
        smoothing=0.1,
    )

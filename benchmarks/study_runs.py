"""The per-run records of a fallback study (``safety-monitor fallbacks ... --runs FILE``), read
for the scripts that analyse them (``step_capture_region.py``, ``compare_runs.py``)."""

from __future__ import annotations

import json
from pathlib import Path

from robots.errors import SafetyMonitorError

# The keys every record of ``fallbacks --runs`` has had (the scripts read them; a record without
# one ended in a KeyError).
REQUIRED = ("fault", "force_n", "direction_deg", "body", "seed", "fallback", "would_fall", "fell", "recovered")


def read_runs(path: Path) -> list[dict[str, object]]:
    """The runs of one ``fallbacks --runs`` file: a line that is no JSON object with a robot and
    the keys of a run is refused by its number."""
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise SafetyMonitorError(f"{path}:{number} is no JSON ({exc.msg})", "runs") from None
        if not (isinstance(row, dict) and isinstance(row.get("robot"), str)):
            raise SafetyMonitorError(f"{path}:{number} is not a run of `safety-monitor fallbacks --runs`", "runs")
        if missing := [key for key in REQUIRED if key not in row]:
            raise SafetyMonitorError(f"{path}:{number} lacks {', '.join(missing)}: not a whole run record", "runs")
        rows.append(row)
    return rows

"""Two fallback studies of the same draw, push by push: which runs changed outcome.

Run: python benchmarks/compare_runs.py BEFORE.jsonl AFTER.jsonl [--fallback step]
Each file is the per-run record of ``safety-monitor fallbacks ... --runs FILE``, the same command
run on two checkouts (or with two settings): the same pushes, so the runs pair up by their push
(fault, force, azimuth, body, seed) and fallback. Printed: per file the would-fall pushes the
fallback saved and the safe ones it floored; how many runs end the same way and how many with the
same figures to the last digit (fall time, impact speed, engagement time, joint-limit excess);
and each run whose outcome changed. Files of different draws are refused: their runs do not pair.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from script_errors import run_main
from study_runs import read_runs

from robots.errors import SafetyMonitorError

_FIGURES = ("fall_s", "impact_torso_speed_mps", "engaged_s", "joint_limit_excess_rad")


def _key(row: dict[str, object]) -> tuple[object, ...]:
    return (row.get("fault"), row.get("force_n"), row.get("direction_deg"), row.get("body"), row.get("seed"))


def _outcome(row: dict[str, object]) -> str:
    return "recovered" if row.get("recovered") else "fell" if row.get("fell") else "not standing"


def _pair(before: list[dict[str, object]], after: list[dict[str, object]], fallback: str) -> list[tuple[dict, dict]]:
    """The runs of ``fallback`` in both files, paired by push; refused when the pushes differ."""
    runs = [{_key(r): r for r in rows if r.get("fallback") == fallback} for rows in (before, after)]
    if not runs[0]:
        raise SafetyMonitorError(f"the first file has no run of fallback {fallback!r}", "fallback")
    if runs[0].keys() != runs[1].keys():
        only = len(runs[0].keys() - runs[1].keys()), len(runs[1].keys() - runs[0].keys())
        raise SafetyMonitorError(
            f"the files are not of the same draw: {only[0]} pushes only in the first, {only[1]} only in the "
            "second (run the same command: robot, count, faults, seed, directions, severities)",
            "runs",
        )
    return [(runs[0][k], runs[1][k]) for k in runs[0]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("before", type=Path, help="JSON Lines file of `safety-monitor fallbacks --runs`")
    parser.add_argument("after", type=Path, help="the same study's, run otherwise")
    parser.add_argument("--fallback", default="step", help="the fallback whose runs are compared")
    args = parser.parse_args()
    for path in (args.before, args.after):
        if not path.is_file():
            parser.error(f"{path} is {'a folder' if path.is_dir() else 'no such file'}: give the JSON Lines file")
    pairs = _pair(read_runs(args.before), read_runs(args.after), args.fallback)
    for name, side in (("before", 0), ("after", 1)):
        rows = [pair[side] for pair in pairs]
        unsafe = [r for r in rows if r.get("would_fall")]
        saved = sum(1 for r in unsafe if r.get("recovered"))
        floored = sum(1 for r in rows if not r.get("would_fall") and not r.get("recovered"))
        print(
            f"{name:<6} {args.fallback}: recovered {saved} of {len(unsafe)} would-fall pushes, "
            f"{floored} of {len(rows) - len(unsafe)} safe ones not standing"
        )
    same = [(a, b) for a, b in pairs if _outcome(a) == _outcome(b)]
    exact = sum(1 for a, b in same if all(a.get(f) == b.get(f) for f in _FIGURES))
    print(f"the same outcome in {len(same)} of {len(pairs)} runs, {exact} of them with the same figures")
    for a, b in pairs:
        if _outcome(a) != _outcome(b):
            kind = "would fall" if a.get("would_fall") else "safe"
            print(
                f"  {a.get('fault')} {float(a.get('force_n', 0)):.1f} N at {float(a.get('direction_deg', 0)):.1f} deg "
                f"({float(a.get('severity', 0)):.2f}x, {kind}, seed {a.get('seed')}): {_outcome(a)} -> {_outcome(b)}"
            )


if __name__ == "__main__":
    run_main(main)

"""The in-thread monitor's cost per tick, this checkout against another one, side by side in one run.

Run: python benchmarks/monitor_compare.py --before /path/to/older/checkout [--rounds 3] [--spread]
[--process] [--rate 1000]

Each round runs ``benchmarks/monitor_tick.py`` (the older checkout's own script, model and code,
and this one's; which goes first alternates between rounds) in fresh processes, so that both see
the same host load, on the same loop (without the standing QP's sole release on both sides when
the older script does not know ``--no-sole-release``); the table
gives the median over rounds of each line's p50 and p99 and their ratio (this / before). Make the
older checkout with ``git worktree add /tmp/before <commit>``.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
from checkout_run import run_in_checkout
from script_errors import checkout, positive_int, run_main

from safety_monitor.pretrained import pretrained_dir

HERE = Path(__file__).resolve().parents[1]
_LINE = re.compile(r"^\s+(?P<name>.+?)\s+p50\s+(?P<p50>[\d.]+) us\s+p99\s+(?P<p99>[\d.]+) us")


def _run(checkout: Path, model: str, extra: list[str]) -> dict[str, tuple[float, float]]:
    out = run_in_checkout(checkout, ["benchmarks/monitor_tick.py", "--model", model, *extra])
    rows = {}
    for line in out.splitlines():
        if m := _LINE.match(line):
            rows[re.sub(r"\s*\(\d+\)", "", m["name"]).strip()] = (float(m["p50"]), float(m["p99"]))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--before", required=True, type=checkout, help="the older checkout")
    parser.add_argument(
        "--before-model",
        default="safety_monitor/pretrained/talos",
        help="its model, relative to it (models/talos in a checkout from before the restructuring)",
    )
    parser.add_argument("--model", default=str(pretrained_dir("talos")), help="this checkout's model")
    parser.add_argument("--rounds", type=positive_int, default=3)
    parser.add_argument("--spread", action="store_true", help="this checkout's monitor with spread_sample")
    parser.add_argument("--process", action="store_true", help="both checkouts' ProcessMonitor (--monitor process)")
    parser.add_argument("--rate", type=positive_int, default=None, help="the controller's rate [Hz] in both")
    header = (
        f"{'line':<44} {'before p50':>10} {'this p50':>9} {'ratio':>6} {'before p99':>11} {'this p99':>9} {'ratio':>6}"
    )
    args = parser.parse_args()
    if args.spread and args.process:
        parser.error("--spread is the in-thread monitor's: ProcessMonitor's worker samples whole")
    runs: dict[str, list[dict[str, tuple[float, float]]]] = {"before": [], "this": []}
    both = ["--monitor", "process"] if args.process else []
    both += [] if args.rate is None else ["--rate", str(args.rate)]
    # The same loop on both sides: the older script's loop has no sole release unless it knows
    # the flag (2026-12-24 on), so this one runs without it then (until that day, only this side's
    # loop carried the plugin).
    older_script = (args.before / "benchmarks" / "monitor_tick.py").read_text()
    same_loop = [] if "--no-sole-release" in older_script else ["--no-sole-release"]
    extra = {
        "before": (args.before.resolve(), args.before_model, both),
        "this": (HERE, args.model, both + same_loop + (["--spread"] if args.spread else [])),
    }
    for k in range(args.rounds):
        for name in ("before", "this") if k % 2 == 0 else ("this", "before"):  # no side always goes first
            runs[name].append(_run(*extra[name]))
    loop = "without the sole release" if same_loop else "with the sole release"
    print(
        f"monitor_tick.py, median over {args.rounds} alternating rounds [us], both loops {loop}: "
        f"before ({args.before}) vs this one"
    )
    print(header)
    for name in runs["this"][0]:
        t = np.median([r[name] for r in runs["this"]], axis=0)
        if not all(name in r for r in runs["before"]):  # a line the older script does not print
            print(f"{name:<44} {'-':>10} {t[0]:>9.1f} {'':>6} {'-':>11} {t[1]:>9.1f}")
            continue
        b = np.median([r[name] for r in runs["before"]], axis=0)
        ratios = t / b
        print(f"{name:<44} {b[0]:>10.1f} {t[0]:>9.1f} {ratios[0]:>6.2f} {b[1]:>11.1f} {t[1]:>9.1f} {ratios[1]:>6.2f}")


if __name__ == "__main__":
    run_main(main)

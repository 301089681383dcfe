"""The standing loop's speed, this checkout against another one, alternated in fresh processes.

Run: python benchmarks/loop_compare.py --before /path/to/older/checkout [--rounds 6]
    [--solver daqp] [--rate 500] [--seconds 3]

Each round runs the same loop in a fresh process with the older checkout's code and one with
this one's (``PYTHONPATH`` set to each; which goes first alternates between rounds), twice each:
Talos standing under the QP, plant 1 kHz, controller at ``--rate``, an abrupt forward push at
half the measured threshold at 1 s. Per run: the real-time factor (plant + controller) and the
controller tick's p50 / p99. The host's speed moves between runs by more than a controller
change does (up to 2x on a KVM guest), so the figures to compare are the medians over all runs
and the per-round ratios, not one run against one. Make the older checkout with
``git worktree add /tmp/before <commit>``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from checkout_run import run_in_checkout
from script_errors import checkout, positive_float, positive_int, run_main

HERE = Path(__file__).resolve().parents[1]

# One process, one checkout: what it imports comes from PYTHONPATH (checked), what it prints is
# one JSON line per loop run.
_CHILD = """
import json, sys, time
from dataclasses import replace
import numpy as np
import controller
assert controller.__file__.startswith(sys.argv[1]), controller.__file__
from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.standing_qp import StandingQP
from robots import load_spec
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push
solver, rate, seconds, repeats = sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
spec = load_spec("talos")
scene = build_scene(spec)
gains = replace(gains_for("talos"), rate_hz=rate)
push = make_push(spec, "abrupt", 0.5 * threshold_n(spec.name, "abrupt"), 1.0)
torso = scene.torso_body_id
for _ in range(repeats):
    qp = StandingQP(spec, gains, solver=solver)
    loop = ControlLoop(scene, qp)
    loop.reset(standing_configuration(spec, qp.model))
    t0 = time.perf_counter()
    loop.run(seconds, lambda t: (torso, push.force(t)) if push.start_s <= t < push.end_s else None)
    wall = time.perf_counter() - t0
    tick = np.array(loop.record.controller_tick_s[10:]) * 1e6  # not the start (benchmarks/steady.py, absent before)
    print(json.dumps({"rtf": seconds / wall, "p50": float(np.percentile(tick, 50)),
                      "p99": float(np.percentile(tick, 99)), "com_z": float(loop.record.com_height_m[-1])}))
"""


def _run(checkout: Path, solver: str, rate: float, seconds: float, repeats: int) -> list[dict[str, float]]:
    out = run_in_checkout(checkout, ["-c", _CHILD, str(checkout), solver, str(rate), str(seconds), str(repeats)])
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--before", required=True, type=checkout, help="the older checkout")
    parser.add_argument("--rounds", type=positive_int, default=6)
    parser.add_argument("--solver", default="daqp", choices=("osqp", "daqp"), help="the standing QP's solver")
    parser.add_argument("--rate", type=positive_float, default=500.0, help="controller rate [Hz]")
    parser.add_argument("--seconds", type=positive_float, default=3.0, help="simulated time per run [s]")
    args = parser.parse_args()
    checkouts = {"before": args.before.resolve(), "this": HERE}
    runs: dict[str, list[dict[str, float]]] = {"before": [], "this": []}
    ratios = []
    for k in range(args.rounds):
        medians = {}
        order = ("before", "this") if k % 2 == 0 else ("this", "before")  # no side always goes first
        for name in order:
            got = _run(checkouts[name], args.solver, args.rate, args.seconds, 2)
            runs[name] += got
            medians[name] = float(np.median([r["rtf"] for r in got]))
        ratios.append(medians["this"] / medians["before"])
        print(f"  round {k + 1}: real-time factor before {medians['before']:5.2f}x, this {medians['this']:5.2f}x")
    print(
        f"talos, {args.solver}, controller {args.rate:.0f} Hz, {args.seconds:g} s a run, "
        f"{len(runs['this'])} runs of each, alternated"
    )
    print(f"  {'':<8} {'RTF median':>10} {'RTF range':>13} {'tick p50 median [us]':>21} {'tick p99 median [us]':>21}")
    for name, got in runs.items():
        rtf = [r["rtf"] for r in got]
        print(
            f"  {name:<8} {np.median(rtf):9.2f}x {min(rtf):5.2f}-{max(rtf):5.2f}x "
            f"{np.median([r['p50'] for r in got]):21.0f} {np.median([r['p99'] for r in got]):21.0f}"
        )
    print(f"  per-round ratio of RTF medians (this / before): {', '.join(f'{r:.2f}' for r in ratios)}")
    same = {round(r["com_z"], 9) for r in runs["before"]} == {round(r["com_z"], 9) for r in runs["this"]}
    print(f"  final CoM height the same in both: {same} (a changed controller may change it)")


if __name__ == "__main__":
    run_main(main)

"""What the standing QP's sole release (controller/sole_release.py) costs the control tick.

    python benchmarks/sole_release_cost.py [--robot talos] [--rounds 4] [--seconds 3]

The loop of ``simulate`` (plant 1 kHz, controller at its rate, OSQP) under a safe push (0.5 x the
forward abrupt threshold, at 1.0 s), run with and without ``SoleRelease``, alternated for
``--rounds`` rounds in this one process: the control tick's p50 / p99 (controller and plugins) of
each and their ratio, and the plugin's own ``on_tick`` (the soles' loads read and judged). No
sole lifts on this push, so both runs follow the same trajectory: the difference is the
plugin's reading alone. Medians over the rounds; the side that runs first swaps each round.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from script_errors import positive_float, positive_int, run_main
from steady import WARMUP_NOTE, steady

from controller.sole_release import SoleRelease
from robots import load_spec
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push, simulate_push


def _run(robot: str, seconds: float, sole_release: bool) -> tuple[np.ndarray, np.ndarray]:
    spec = load_spec(robot)
    push = make_push(spec, "abrupt", 0.5 * threshold_n(robot, "abrupt", 0.0), 1.0)
    own: list[float] = []
    original = SoleRelease.on_tick

    def timed(self: SoleRelease, tick) -> None:  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        original(self, tick)
        own.append(time.perf_counter() - start)

    SoleRelease.on_tick = timed  # type: ignore[method-assign]
    try:
        result, loop = simulate_push(spec, push, duration_s=seconds, sole_release=sole_release)
    finally:
        SoleRelease.on_tick = original  # type: ignore[method-assign]
    if result.fell:
        raise SystemExit(f"{robot} fell under the benchmark's push: no comparison")
    # After the start's transient; the run without the plugin has no on_tick of its own to time.
    return steady(loop.record.controller_tick_s) * 1e6, (steady(own) * 1e6 if sole_release else np.zeros(0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--rounds", type=positive_int, default=4)
    parser.add_argument("--seconds", type=positive_float, default=3.0)
    args = parser.parse_args()
    rows: dict[bool, list[tuple[float, float]]] = {True: [], False: []}
    own_p50, own_p99 = [], []
    for k in range(args.rounds):
        for flag in (False, True) if k % 2 == 0 else (True, False):
            ticks, own = _run(args.robot, args.seconds, flag)
            rows[flag].append((float(np.percentile(ticks, 50)), float(np.percentile(ticks, 99))))
            if flag:
                own_p50.append(float(np.percentile(own, 50)))
                own_p99.append(float(np.percentile(own, 99)))
    without = np.median(np.array(rows[False]), axis=0)
    with_release = np.median(np.array(rows[True]), axis=0)
    print(
        f"{args.robot}, {args.seconds:g} s under a safe push, {args.rounds} alternated rounds, medians [us]; "
        f"{WARMUP_NOTE}"
    )
    print("| control tick | p50 | p99 |\n| --- | --- | --- |")
    print(f"| without the sole release | {without[0]:.1f} | {without[1]:.1f} |")
    print(f"| with it | {with_release[0]:.1f} | {with_release[1]:.1f} |")
    print(f"| ratio | {with_release[0] / without[0]:.3f} | {with_release[1] / without[1]:.3f} |")
    print(f"| SoleRelease.on_tick alone | {np.median(own_p50):.1f} | {np.median(own_p99):.1f} |")


if __name__ == "__main__":
    run_main(main)

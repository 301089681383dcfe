"""Where the controller tick's tail comes from: OSQP iterations, the solve, the assembly.

    python benchmarks/tick_tails.py [--robot talos] [--seconds 8] [--gc-period 5000]

Runs the loop (plant 1 kHz, controller 500 Hz) with a push at half the abrupt threshold, keeps
each tick's OSQP iteration count, solve time and compute time, and prints the tick's p50/p99,
the iteration histogram with each count's median solve and compute times, and for the ticks over
the p99 their iterations and how their time splits into solve, assembly (Pinocchio, the
formulation's rows, the torques) and the loop's own work (state read, plugins), against the
median tick. ``--gc-period 0`` leaves Python's garbage collector running during the loop.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from script_errors import positive_float, run_main
from steady import WARMUP_TICKS, steady

from controller.gains import gains_for
from controller.interface import ControlOutput
from controller.loop import ControlLoop
from controller.standing_qp import StandingQP
from robots import load_spec
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--seconds", type=positive_float, default=8.0)
    parser.add_argument("--gc-period", type=int, default=5000, help="ControlLoop.gc_period_ticks (0: collector on)")
    args = parser.parse_args()
    spec = load_spec(args.robot)
    scene = build_scene(spec)
    controller = StandingQP(spec, gains_for(spec.name))
    loop = ControlLoop(scene, controller, gc_period_ticks=args.gc_period)
    outputs: list[ControlOutput] = []
    compute = controller.compute

    def recorded(q: np.ndarray, v: np.ndarray) -> ControlOutput:
        out = compute(q, v)
        outputs.append(out)
        return out

    controller.compute = recorded  # type: ignore[method-assign]
    loop.reset(standing_configuration(spec, controller.model))
    push = make_push(spec, "abrupt", 0.5 * threshold_n(spec.name, "abrupt"), 1.0)
    torso = scene.torso_body_id
    start = time.perf_counter()
    loop.run(args.seconds, lambda t: (torso, push.force(t)) if push.start_s <= t < push.end_s else None)
    wall = time.perf_counter() - start
    # The first ticks are the start (tick 0 the solver's cold start, OSQP about 170 iterations),
    # left out of the figures as in every benchmark (steady.py); the first printed on its own.
    tick = steady(loop.record.controller_tick_s) * 1e6
    iterations = steady([o.iterations for o in outputs]).astype(int)
    solve = steady([o.solve_time_s for o in outputs]) * 1e6
    total = steady([o.total_time_s for o in outputs]) * 1e6
    p50, p99 = np.percentile(tick, [50, 99])
    print(
        f"{spec.name}: {len(tick)} ticks after the first {WARMUP_TICKS}, tick p50 {p50:.0f} us, p99 {p99:.0f} us "
        f"(x{p99 / p50:.2f}), max {tick.max():.0f} us, real-time factor {args.seconds / wall:.2f}; the first "
        f"(cold start) {loop.record.controller_tick_s[0] * 1e6:.0f} us, {outputs[0].iterations} iterations"
    )
    print("| OSQP iterations | ticks | solve p50 [us] | compute p50 [us] |")
    print("| --- | --- | --- | --- |")
    for count in np.unique(iterations):
        mask = iterations == count
        print(f"| {count} | {mask.sum()} | {np.median(solve[mask]):.0f} | {np.median(total[mask]):.0f} |")
    top = tick > p99
    values, numbers = np.unique(iterations[top], return_counts=True)
    counts = ", ".join(f"{int(k)}: {int(n)}" for k, n in zip(values, numbers, strict=True))
    print(
        f"ticks over the p99 ({top.sum()}): iterations {{{counts}}}; "
        f"mean solve {solve[top].mean():.0f} us (median tick {np.median(solve):.0f}), assembly "
        f"{(total - solve)[top].mean():.0f} us ({np.median(total - solve):.0f}), loop's own "
        f"{(tick - total)[top].mean():.0f} us ({np.median(tick - total):.0f})"
    )


if __name__ == "__main__":
    run_main(main)

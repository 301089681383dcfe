"""Cost of the step fallback's ticks against the standing QP's, side by side in one run.

Run: python benchmarks/step_tick.py [--robot talos] [--severity 1.3] [--rounds 3] [--swing-s 0.2 0.3]
    [--solver daqp osqp] [--joint-limits on off] [--contact-wrench-cone on off]
Each round runs the same forward push: standing QP only (the robot falls), then with the step
fallback engaged at the push onset, once per variant asked for (every combination of the swing
times, QP solvers, joint-limit rows and soles' wrench rows given: the contact wrench cone's or the
separate ones; default: the fallback's own settings), in turn, so
that the variants are compared in one run. Per control tick it prints p50 / p99 [us] of the
standing QP's ticks, of the step's single-support and double-support ticks, and of the ticks that
switch a contact (the QP's workspace is rebuilt there).
"""

from __future__ import annotations

import argparse
import itertools
from dataclasses import replace

import numpy as np
from script_errors import positive_int, run_main
from steady import WARMUP_NOTE, steady

from controller.step_fallback import STEP_CONFIGS, Phase, StepConfig, StepFallback
from robots import load_spec
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push, simulate_push
from safety_monitor.scenarios.parallel import OnsetTrigger


class PhaseLog:
    """Wraps the fallback's command to note each tick's phase and whether it switched."""

    def __init__(self, step: StepFallback) -> None:
        self.step, self.phases, self.switched = step, [], []
        self._command = step.command
        step.command = self  # type: ignore[method-assign]

    def __call__(self, tick: object) -> np.ndarray:
        revision = self.step.controller.formulation.revision
        out = self._command(tick)  # type: ignore[arg-type]
        self.phases.append(self.step.phase)
        self.switched.append(self.step.controller.formulation.revision != revision)
        return out


def _us(values: list[float]) -> str:
    if not values:
        return "-"
    a = np.array(values) * 1e6
    return f"{np.percentile(a, 50):7.0f} / {np.percentile(a, 99):7.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--severity", type=float, default=1.3)
    parser.add_argument("--rounds", type=positive_int, default=3)
    parser.add_argument("--swing-s", type=float, nargs="+", default=None, help="swing times [s] to compare")
    parser.add_argument("--solver", nargs="+", default=["daqp"], help="the step QP's solvers to compare")
    parser.add_argument("--joint-limits", nargs="+", choices=("on", "off"), default=None, help="with/without")
    parser.add_argument(
        "--contact-wrench-cone", nargs="+", choices=("on", "off"), default=None, help="the soles' rows: with/without"
    )
    args = parser.parse_args()
    spec = load_spec(args.robot)
    push = make_push(spec, "abrupt", args.severity * threshold_n(spec.name, "abrupt", 0.0), 1.5, 0.0)
    base = STEP_CONFIGS.get(spec.name, StepConfig())
    swings = [base.swing_s] if args.swing_s is None else args.swing_s
    limits = [base.joint_limits] if args.joint_limits is None else [x == "on" for x in args.joint_limits]
    cone_args = args.contact_wrench_cone
    cones = [base.contact_wrench_cone] if cone_args is None else [x == "on" for x in cone_args]
    variants: dict[str, tuple[StepConfig, str]] = {
        f"{swing:.2f} s, {solver}, joint limits {'on' if on else 'off'}, wrench cone {'on' if cone else 'off'}": (
            replace(base, swing_s=swing, joint_limits=on, contact_wrench_cone=cone),
            solver,
        )
        for swing, solver, on, cone in itertools.product(swings, args.solver, limits, cones)
    }
    standing: list[float] = []
    ticks_by: dict[str, tuple[list[float], list[float], list[float]]] = {label: ([], [], []) for label in variants}
    for _ in range(args.rounds):
        _, plain = simulate_push(spec, push)
        up = [
            t
            for t, h in zip(plain.record.controller_tick_s, plain.record.com_height_m, strict=True)
            if h > 0.8 * plain.record.com_height_m[0]
        ]
        standing += list(steady(up))  # the standing QP's ticks while upright, after the start
        for label, (config, solver) in variants.items():
            single, double, switch = ticks_by[label]
            step = StepFallback(spec, config, solver=solver)
            log = PhaseLog(step)
            _, loop = simulate_push(spec, push, plugins=(OnsetTrigger(push.start_s),), fallback=step)
            ticks = [
                t
                for t, s in zip(loop.record.controller_tick_s, loop.record.command_source, strict=True)
                if s == "fallback step"
            ]
            for t, phase, switched in zip(ticks, log.phases, log.switched, strict=True):
                (switch if switched else single if phase is Phase.SWING else double).append(t)
    print(f"{args.robot}, {args.severity}x forward push, {args.rounds} rounds; control tick p50 / p99 [us]")
    print(f"  standing QP (upright)              {_us(standing)}   ({len(standing)} ticks, {WARMUP_NOTE})")
    for label, (single, double, switch) in ticks_by.items():
        print(f"  step {label}")
        print(f"    single support                   {_us(single)}   ({len(single)} ticks)")
        print(f"    double support                   {_us(double)}   ({len(double)} ticks)")
        print(f"    contact switch                   {_us(switch)}   ({len(switch)} ticks)")
        ratio = (
            np.percentile(np.array(single), 99) / np.percentile(np.array(standing), 99)
            if single and standing
            else float("nan")
        )
        print(f"    p99 single support / standing    {ratio:.2f}")


if __name__ == "__main__":
    run_main(main)

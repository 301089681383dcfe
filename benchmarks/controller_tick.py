"""Per-tick cost of the standing controller and real-time factor of plant + controller.

Run: python benchmarks/controller_tick.py [--robot talos] [--seconds 3]

1. Runs the loop (plant 1 kHz, controller at its configured rate; the standing QP's sole release
   in it, as every simulation of the library has, unless --no-sole-release) with a push at half
   the measured abrupt threshold: the control tick (state read, controller and plugins: with the
   sole release, its on_tick too) and the real-time factor; then records every QP of a run
   without plugins.
2. Replays the same recorded QPs, side by side, through: OSQP with its workspace kept (default),
   qpsolvers' one-shot OSQP (a new workspace per call), DAQP called directly (ours, and with
   DAQP's own equality reduction, its default) and the dense solvers installed (daqp,
   proxqp, quadprog).
3. Prints p50/p99 of each, their ratio to the default, and the real-time factor.
4. Times a contact change (one sole removed): the first time a contact set is met, the
   formulation is stacked again and the solver set up for it on the next tick; the controller
   keeps that workspace, so the same change again costs less (both printed).
5. The host's share of the tail: the same loop again (without plugins), each tick also timing a
   twin controller on one fixed state (the same work every tick: the same assembly, the same QP and iterations).
   Its p99 / p50 is what this host does to a constant workload between plant steps; the
   controller's own tail is what its ratio has beyond that.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import qpsolvers
from script_errors import positive_float, run_main
from steady import WARMUP_NOTE, steady

from controller.gains import gains_for
from controller.interface import ControlOutput
from controller.loop import ControlLoop
from controller.qp_solvers import DaqpBackend, QPBackend, QPResult, make_backend
from controller.sole_release import SoleRelease
from controller.standing_qp import StandingQP
from robots import load_spec
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push


class RecordingBackend:
    """Wraps the default backend and keeps a copy of every QP."""

    def __init__(self, inner: QPBackend) -> None:
        self.inner = inner
        self.name = inner.name
        self.problems: list[tuple[np.ndarray, ...]] = []

    def solve(self, H: np.ndarray, g: np.ndarray, A: np.ndarray, l: np.ndarray, u: np.ndarray) -> QPResult:
        self.problems.append((H.copy(), g.copy(), A.copy(), l.copy(), u.copy()))
        return self.inner.solve(H, g, A, l, u)


class FixedStateTwin:
    """Drives the robot with ``inner``; on every tick also times ``twin`` on one fixed state."""

    def __init__(self, inner: StandingQP, twin: StandingQP, q: np.ndarray, v: np.ndarray) -> None:
        self.inner, self.twin, self.q, self.v = inner, twin, q, v
        self.rate_hz, self.model, self.nv, self.nj = inner.rate_hz, inner.model, inner.nv, inner.nj
        self.times: list[float] = []

    def reset(self, q_ref: np.ndarray) -> None:
        self.inner.reset(q_ref)
        self.twin.reset(q_ref)

    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
        output = self.inner.compute(q, v)
        t = time.perf_counter()
        self.twin.compute(self.q, self.v)
        self.times.append(time.perf_counter() - t)
        return output


def _us(samples: list[float]) -> tuple[float, float]:
    a = np.array(samples) * 1e6
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def main() -> None:
    warnings.filterwarnings("ignore", module="qpsolvers")  # its dense-to-sparse conversion notice
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--seconds", type=positive_float, default=3.0)
    parser.add_argument(
        "--no-sole-release",
        dest="sole_release",
        action="store_false",
        help="the first runs' loop without the standing QP's sole release (every simulation of the library carries it)",
    )
    args = parser.parse_args()
    spec = load_spec(args.robot)
    scene = build_scene(spec)

    # Loop without recording: real-time factor and controller tick, OSQP and DAQP alternated.
    # Half the measured abrupt threshold: a push the controller must survive.
    push = make_push(spec, "abrupt", 0.5 * threshold_n(spec.name, "abrupt"), 1.0)
    torso = scene.torso_body_id
    q0 = standing_configuration(spec, StandingQP(spec, gains_for(spec.name)).model)
    for run in range(2):
        for solver in ("osqp", "daqp"):
            controller = StandingQP(spec, gains_for(spec.name), solver=solver)
            loop = ControlLoop(scene, controller, plugins=[SoleRelease(controller)] if args.sole_release else [])
            loop.reset(q0)
            t0 = time.perf_counter()
            loop.run(args.seconds, lambda t: (torso, push.force(t)) if push.start_s <= t < push.end_s else None)
            wall = time.perf_counter() - t0
            tick_p50, tick_p99 = _us(steady(loop.record.controller_tick_s))
            if run == 0 and solver == "osqp":
                print(
                    f"{spec.name}: plant {1 / scene.model.opt.timestep:.0f} Hz, controller "
                    f"{controller.gains.rate_hz:.0f} Hz, {args.seconds:.1f} s simulated, {WARMUP_NOTE}; the first "
                    "runs' loop " + ("with the sole release" if args.sole_release else "without the sole release")
                )
            print(
                f"  run {run + 1} {solver:<5} control tick (state read + model + QP + plugins)   "
                f"p50 {tick_p50:7.1f} us   "
                f"p99 {tick_p99:7.1f} us   p99/p50 {tick_p99 / tick_p50:4.2f}   real-time factor (plant + controller) "
                f"{args.seconds / wall:5.2f}x   solver failures {loop.counters.solver_failures}"
            )
    # The host's share: the same loop, a twin timed on one fixed state every tick.
    for solver in ("osqp", "daqp"):
        twin = FixedStateTwin(
            StandingQP(spec, gains_for(spec.name), solver=solver),
            StandingQP(spec, gains_for(spec.name), solver=solver),
            q0,
            np.zeros(len(q0) - 1),
        )
        # No plugins (a sole release must be built on the loop's own controller, here the twin
        # wrapper): the fixed state's tick is the controller's alone.
        loop = ControlLoop(scene, twin)
        loop.reset(q0)
        loop.run(args.seconds, lambda t: (torso, push.force(t)) if push.start_s <= t < push.end_s else None)
        fixed_p50, fixed_p99 = _us(steady(twin.times))
        print(
            f"  {solver:<5} the controller's tick on one fixed state, in the loop (no plugins)   "
            f"p50 {fixed_p50:7.1f} us   "
            f"p99 {fixed_p99:7.1f} us   p99/p50 {fixed_p99 / fixed_p50:4.2f}   (the host's share of the tail)"
        )

    # Record the QPs of a run of the same push (no plugins: the QPs alone), then replay them
    # through every backend.
    controller = StandingQP(spec, gains_for(spec.name))
    recorder = RecordingBackend(controller.backend)
    controller.backend = recorder
    loop = ControlLoop(scene, controller)
    loop.reset(q0)
    loop.run(args.seconds, lambda t: (torso, push.force(t)) if push.start_s <= t < push.end_s else None)
    problems = recorder.problems
    equality = controller.equality_rows
    candidates = ["osqp", "qpsolvers:osqp", "daqp", "daqp-reduced"] + [
        f"qpsolvers:{s}" for s in ("daqp", "proxqp", "quadprog") if s in qpsolvers.available_solvers
    ]
    print(f"  replaying {len(problems)} recorded QPs ({controller.n} variables, {controller.m} constraint rows)")
    results = {}
    reference = None
    for name in candidates:
        if name == "osqp":
            backend = make_backend("osqp", controller.n, controller.m, equality, *controller.sparsity_patterns())
        elif name == "daqp-reduced":  # DAQP with its own equality reduction (its default; off in ours)
            backend = DaqpBackend(equality, reduce_equalities=True)
        else:
            backend = make_backend(name, controller.n, controller.m, equality)
        times, xs, failures = [], [], 0
        for H, g, A, l, u in problems:
            t = time.perf_counter()
            result = backend.solve(H, g, A, l, u)
            times.append(time.perf_counter() - t)
            failures += result.x is None
            xs.append(result.x)
        results[name] = _us(times)
        if reference is None:
            reference = xs
        gaps = [np.abs(x - r).max() for x, r in zip(xs, reference, strict=True) if x is not None and r is not None]
        # Whether a gap in x is a worse answer or another one as good (a flat direction of the
        # objective, as the split of a sole's force over its corners): the objective against
        # OSQP's, and how far each answer leaves its constraints.
        cost_gaps, violations = [], []
        for (H, g, A, lower, upper), x, r in zip(problems, xs, reference, strict=True):
            if x is None or r is None:
                continue
            cost, cost_ref = 0.5 * x @ H @ x + g @ x, 0.5 * r @ H @ r + g @ r
            cost_gaps.append((cost - cost_ref) / max(abs(cost_ref), 1e-12))
            ax = A @ x
            violations.append(float(np.max(np.maximum(lower - ax, ax - upper), initial=0.0)))
        p50, p99 = results[name]
        nan = float("nan")
        low, high = (min(cost_gaps), max(cost_gaps)) if cost_gaps else (nan, nan)
        print(
            f"  {name:<16} p50 {p50:8.1f} us   p99 {p99:8.1f} us   x{p50 / results['osqp'][0]:5.2f} of osqp p50"
            f"   failures {failures}   max |x - x_osqp| {max(gaps) if gaps else nan:.2e}"
            f"   cost vs osqp's {low:+.1e} .. {high:+.1e}"
            f"   max violation {max(violations) if violations else nan:.1e}"
        )

    # A contact change: the next tick stacks the smaller problem and sets the solver up for it,
    # the first time a contact set is met (cold: a fresh controller per sample); the controller
    # keeps one workspace per contact set, so the same change again reuses it (kept). Until
    # 2026-12-24 this timed 20 changes on one controller, 19 of them kept, as "rebuild".
    sole = spec.soles[1].frame
    zero = np.zeros(len(q0) - 1)
    cold, kept, ticks = [], [], []
    for _ in range(10):
        controller = StandingQP(spec, gains_for(spec.name))
        controller.reset(q0)
        controller.compute(q0, zero)
        for times in (cold, kept):  # the sole off and back on, twice: the second time kept
            t = time.perf_counter()
            contact = controller.remove_contact(sole)
            controller.compute(q0, zero)
            times.append(time.perf_counter() - t)
            controller.add_contact(contact)
            controller.compute(q0, zero)
        t = time.perf_counter()
        controller.compute(q0, zero)
        ticks.append(time.perf_counter() - t)
    print(
        f"  contact change + first tick, a new contact set  p50 {_us(cold)[0]:7.1f} us   "
        f"the same change again {_us(kept)[0]:7.1f} us   (a tick with no change: {_us(ticks)[0]:7.1f} us)"
    )


if __name__ == "__main__":
    run_main(main)

"""Cost of the online fall monitor per control tick, and the real-time factor with it, side by side.

Run: python benchmarks/monitor_tick.py [--model DIR] [--seconds 4] [--rate 1000] [--severity 0.5]
The loop (plant 1 kHz, controller and plugins at --rate) runs twice on the same push: without the
monitor and with it as a plugin. Per tick the state the monitor needs (sole wrenches, torques:
the robot's sensors in a real stack) is built first and timed apart, then the monitor's on_tick.
Ticks are split into sampling ticks (40 Hz: features), inference ticks (the tick after: the
classifier) and the others (timestamp checks only). ``--monitor process`` runs ProcessMonitor
instead: its sampling ticks copy the state to the worker, its inference ticks read the verdict.
``--solver daqp`` runs the controller on DAQP (the real-time factor's other half). The loop carries
the standing QP's sole release (``controller.sole_release.SoleRelease``) as every simulation of
the library does; ``--no-sole-release`` runs it without (before 2026-12-24 these scripts did,
and the real-time factors they printed lacked its cost). ``--spread``
spreads the in-thread monitor's sample over five ticks (``MonitorConfig(spread_sample=True)``):
the sampling tick reads and checks the state, the next three compute the features (the body's,
the contact point, the capture point's margin), the fifth runs the classifier.

Then the stages of the sampling and inference ticks, each timed alone on the states the run
sampled (replayed through a fresh FallMonitor): reading the state (types, shapes, finiteness),
the plausibility gate, the features (Pinocchio), the window bookkeeping, the classifier, and the
tick that alarms (the classifier, then the lead-time classifier and the regressor; once per fall).
A push that falls (``--severity 1.5``) times the run's own alarm tick too: in the thread the
classifier and the lead-time components, with ``--monitor process`` the read of the alarming
verdict (the worker ran them).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any, Protocol

import numpy as np
from script_errors import positive_float, run_main

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.plugins import Plugin, Tick
from controller.sole_release import SoleRelease
from controller.standing_qp import StandingQP
from robots import load_spec
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from robots.spec import RobotSpec
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import make_push
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.monitor import FallMonitor, MonitorConfig
from safety_monitor.runtime.monitor_process import ProcessMonitor
from safety_monitor.runtime.predictor_files import load_predictor
from safety_monitor.runtime.verdict import FallAlarm


class MonitorPlugin(Protocol):
    """What TimedMonitor reads of the plugin it times."""

    @property
    def inferences(self) -> int: ...

    @property
    def alarm(self) -> FallAlarm | None: ...

    def wants_state(self, time_s: float) -> bool: ...

    def on_tick(self, tick: Tick) -> None: ...


class TimedMonitor:
    """Wraps the monitor plugin; times the state building and the monitor apart."""

    name = "timed-fall-monitor"

    def __init__(self, monitor: MonitorPlugin, cpu_time: bool = False) -> None:
        """cpu_time: also keep the control thread's CPU time over each monitor tick
        (``monitor_cpu_us``): a tick much longer in wall time than in CPU time was the thread
        waiting or preempted, not the monitor working."""
        self.monitor = monitor
        self.cpu_time = cpu_time
        self.state_us: list[float] = []
        self.monitor_us: list[float] = []
        self.monitor_cpu_us: list[float] = []
        self.kind: list[str] = []
        self.sampled: list[object] = []

    def on_tick(self, tick: Tick) -> None:
        m = self.monitor
        inferences = m.inferences
        staged = getattr(m, "stage_due", 0)  # a spread sample's stage due (FallMonitor only)
        sampling = m.wants_state(tick.time_s)
        quiet = m.alarm is None
        t0 = time.perf_counter()
        if sampling:
            self.sampled.append(tick.state())  # what the loop builds for the monitor on its sampling ticks
        c1 = time.thread_time() if self.cpu_time else 0.0
        t1 = time.perf_counter()
        m.on_tick(tick)
        t2 = time.perf_counter()
        if self.cpu_time:
            self.monitor_cpu_us.append((time.thread_time() - c1) * 1e6)
        self.state_us.append((t1 - t0) * 1e6)
        self.monitor_us.append((t2 - t1) * 1e6)
        if quiet and m.alarm is not None:
            kind = "alarm"  # the inference that alarmed (in the thread: the lead-time components ran too)
        elif sampling:
            kind = "sampling"
        elif m.inferences != inferences:
            kind = "inference"
        else:
            kind = ("other", "body features", "contact point", "margin")[staged]
        self.kind.append(kind)


def _run(
    spec: RobotSpec,
    plugins: Sequence[Plugin],
    seconds: float,
    rate_hz: float,
    severity: float,
    solver: str,
    sole_release: bool = True,
) -> float:
    """The real-time factor of one run; ``sole_release``: the loop carries the standing QP's
    :class:`~controller.sole_release.SoleRelease` before ``plugins``, as every simulation of the
    library does (run_pushes)."""
    scene = build_scene(spec)
    controller = StandingQP(spec, replace(gains_for(spec.name), rate_hz=rate_hz), solver=solver)
    first: list[Plugin] = [SoleRelease(controller)] if sole_release else []
    loop = ControlLoop(scene, controller, plugins=[*first, *plugins])
    loop.reset(standing_configuration(spec, controller.model))
    push = make_push(spec, "abrupt", severity * threshold_n(spec.name, "abrupt"), 1.0)
    torso = scene.torso_body_id
    start = time.perf_counter()
    loop.run(seconds, lambda t: (torso, push.force(t)) if push.start_s <= t < push.end_s else None)
    return seconds / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", default=str(pretrained_dir("talos")))
    parser.add_argument("--seconds", type=positive_float, default=4.0)
    parser.add_argument("--rate", type=positive_float, default=1000.0, help="controller and plugin rate [Hz]")
    parser.add_argument(
        "--monitor", choices=("thread", "process"), default="thread", help="FallMonitor or ProcessMonitor"
    )
    parser.add_argument(
        "--severity", type=float, default=0.5, help="abrupt push at 1 s over the threshold (0.5: safe, no alarm)"
    )
    parser.add_argument("--solver", default="osqp", help="the controller's QP solver: osqp or daqp")
    parser.add_argument("--spread", action="store_true", help="spread the in-thread monitor's sample over five ticks")
    parser.add_argument(
        "--worker-poll",
        type=float,
        default=None,
        help="ProcessMonitor's worker_poll_s [s], default 0.0005 (0: the worker sleeps in a read and each sample "
        "wakes it); --monitor process only",
    )
    parser.add_argument(
        "--no-sole-release",
        dest="sole_release",
        action="store_false",
        help="run the loop without the standing QP's sole release (every simulation of the library carries it)",
    )
    args = parser.parse_args()
    # Options of the other monitor were taken and ignored (a process run labelled spread).
    if args.spread and args.monitor == "process":
        parser.error("--spread is the in-thread monitor's (--monitor thread): ProcessMonitor's worker samples whole")
    if args.worker_poll is not None and args.monitor == "thread":
        parser.error("--worker-poll is ProcessMonitor's (--monitor process)")
    if args.worker_poll is None:
        args.worker_poll = 0.0005
    spec = load_spec(load_predictor(args.model).robot)  # the loop is the model's robot
    # The baseline first, with no monitor built: a ProcessMonitor's worker, alive and polling,
    # took 4 % of a core from the baseline run and made the monitor look cheaper.
    rtf_without = _run(spec, [], args.seconds, args.rate, args.severity, args.solver, args.sole_release)
    if args.monitor == "thread":
        monitor: FallMonitor | ProcessMonitor = FallMonitor(args.model, spec, MonitorConfig(spread_sample=args.spread))
    else:
        monitor = ProcessMonitor(args.model, spec, worker_poll_s=args.worker_poll)
    timed = TimedMonitor(monitor)
    rtf_with = _run(spec, [timed], args.seconds, args.rate, args.severity, args.solver, args.sole_release)
    ages = ""
    if isinstance(monitor, ProcessMonitor):
        monitor.close()
        ages = (
            f"  verdicts {monitor.inferences}, ticks that found theirs not yet there {monitor.late_ticks}, "
            f"oldest verdict {monitor.max_verdict_age_s * 1e3:.1f} ms after its sample"
        )
    own, state = np.array(timed.monitor_us), np.array(timed.state_us)
    kind = np.array(timed.kind)

    def pcts(a: np.ndarray) -> str:
        if not len(a):
            return "none"
        return f"p50 {np.percentile(a, 50):7.1f} us   p99 {np.percentile(a, 99):7.1f} us   max {a.max():7.1f} us"

    alarm = monitor.alarm
    verdict = f"alarm at {alarm.time_s:.3f} s" if alarm else "no alarm"
    verdict += "; monitor in " + (
        f"a worker process (worker_poll_s {args.worker_poll:g})" if args.monitor == "process" else "the control thread"
    )
    verdict += ", sample spread over five ticks" if args.spread else ""
    verdict += "; the loop with the sole release" if args.sole_release else "; the loop without the sole release"
    print(
        f"{spec.name}, {args.seconds:.1f} s at {args.rate:.0f} Hz, "
        f"abrupt push of {args.severity:g}x the threshold at 1 s; {verdict}"
    )
    print(f"  monitor alone, every tick ({len(own)})       {pcts(own)}")
    for name in ("sampling", "body features", "contact point", "margin", "inference", "alarm", "other"):
        sel = kind == name
        print(f"  monitor alone, {name} ticks ({sel.sum()}){' ' * max(1, 14 - len(name))}{pcts(own[sel])}")
    both = own + state
    print(f"  state for the monitor + monitor, every tick {pcts(both)}")
    print(f"  state for the monitor, sampling ticks      {pcts(state[kind == 'sampling'])}")
    print(
        f"  real-time factor ({args.solver}): plant + controller {rtf_without:.2f}x, "
        f"plant + controller + monitor {rtf_with:.2f}x"
    )
    if ages:
        print(ages)
    print("  stages, each alone on the sampled states (FallMonitor):")
    for name, times in _stages(args.model, spec, timed.sampled).items():
        print(f"    {name:<36} {pcts(np.array(times))}")


def _stages(model: str, spec: RobotSpec, states: list[Any]) -> dict[str, list[float]]:
    """Per-stage times [us] of the monitor's sampling and inference ticks, on ``states``."""
    monitor = FallMonitor(model, spec)
    book = FallMonitor(model, spec)  # the window's bookkeeping timed on its own window
    out = np.zeros(monitor.features.size)
    stages: dict[str, list[float]] = {
        "read the state (types, shapes, finite)": [],
        "plausibility gate": [],
        "features (Pinocchio + arithmetic)": [],
        "whole sampling tick (update)": [],
        "window bookkeeping (commit)": [],
        "classifier (inference tick)": [],
        "alarm tick (+ lead time, regressor)": [],
    }
    # The same windows through a monitor that alarms on each: its inference tick runs the
    # lead-time classifier and, its answer turned to [0, 1] s (a safe window's is over 1 s, and
    # the regressor runs only under it), the regressor as well: the alarm tick, once per fall.
    eager = FallMonitor(model, spec)
    eager.threshold = 0.0
    eager._lead_classifier = _LeadUnderOneSecond(eager._lead_classifier)  # type: ignore[assignment]
    eager._regressor = regressor = _Counted(eager._regressor)  # type: ignore[assignment]
    for k, state in enumerate(states * 3):
        t0 = time.perf_counter()
        monitor.bounds, bounds = _NoGate(), monitor.bounds  # type: ignore[assignment]
        parsed = monitor._parse(state, 0.0)
        t1 = time.perf_counter()
        monitor.bounds = bounds
        bounds.reason(parsed.q, parsed.v, parsed.sole_wrenches, parsed.tau)  # type: ignore[union-attr]
        t2 = time.perf_counter()
        monitor.features.extract(parsed.q, parsed.v, parsed.sole_wrenches, parsed.tau, out)  # type: ignore[union-attr]
        t3 = time.perf_counter()
        monitor.update(state, 0.025 * (k + 1), defer=True)
        t4 = time.perf_counter()
        monitor.advance(0.025 * (k + 1) + 0.001)
        t5 = time.perf_counter()
        monitor.alarm = None  # keep sampling past an alarm
        eager.update(state, 0.025 * (k + 1), defer=True)
        t6 = time.perf_counter()
        eager.advance(0.025 * (k + 1) + 0.001)
        t7 = time.perf_counter()
        if eager.alarm is not None:  # the window was full
            stages["alarm tick (+ lead time, regressor)"].append((t7 - t6) * 1e6)
        eager.alarm = None
        stages["read the state (types, shapes, finite)"].append((t1 - t0) * 1e6)
        stages["plausibility gate"].append((t2 - t1) * 1e6)
        stages["features (Pinocchio + arithmetic)"].append((t3 - t2) * 1e6)
        stages["whole sampling tick (update)"].append((t4 - t3) * 1e6)
        # Timed itself: the whole tick less the stages timed before it read a warmer second pass
        # (a negative median).
        features = out.copy()
        t8 = time.perf_counter()
        book._commit(features, 0.025 * (k + 1))
        stages["window bookkeeping (commit)"].append((time.perf_counter() - t8) * 1e6)
        book._pending_s = None
        stages["classifier (inference tick)"].append((t5 - t4) * 1e6)
    alarms = len(stages["alarm tick (+ lead time, regressor)"])
    if regressor.calls != alarms:
        raise RuntimeError(f"the regressor ran on {regressor.calls} of {alarms} alarm ticks")
    return stages


class _LeadUnderOneSecond:
    """The monitor's lead-time classifier, run as it is, its answer turned to [0, 1] s."""

    def __init__(self, net: Any) -> None:
        self.net = net

    def one(self, x: np.ndarray) -> np.ndarray:
        logits = np.array(self.net.one(x), dtype=float)
        logits[0] = logits.max() + 1e6  # over any interval offset of the model's
        return logits


class _Counted:
    """The monitor's regressor, its runs counted."""

    def __init__(self, net: Any) -> None:
        self.net, self.calls = net, 0

    def one(self, x: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.asarray(self.net.one(x))


class _NoGate:
    """Stands in for the gate while the state's reading is timed alone."""

    def reason(self, *_: object) -> None:
        return None


if __name__ == "__main__":
    run_main(main)

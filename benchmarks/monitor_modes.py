"""The fall monitor's ways of running, side by side in one process: the control thread's cost per
tick and the real-time factor of plant + controller + monitor.

Run: python benchmarks/monitor_modes.py [--rounds 5] [--rate 500] [--solver daqp] [--seconds 4]

Each round runs the same loop as ``benchmarks/monitor_tick.py`` (Talos, plant 1 kHz, a safe
abrupt push at 1 s, no alarm; the standing QP's sole release in the loop unless
``--no-sole-release``) once per mode, the order turned by one mode each round and run backwards
every other round (no mode always first or always after the same one; turning alone kept each
mode's predecessor, so the no-monitor baseline always ran just after a ProcessMonitor's worker had
closed): no monitor; no monitor and no sole release
(its cost); a plugin that does
nothing, timed the same way (its slowest ticks are the host's); ``FallMonitor`` in the control
thread; the same with ``spread_sample``; ``FallMonitor`` with the capture-point reflex beside it
(the reflex reads the whole state and the support polygon every tick; then every 10 ms); ``ProcessMonitor`` with
its worker polling for samples (``worker_poll_s`` 0.5 ms, the default); ``ProcessMonitor`` with
its worker sleeping in a read (``worker_poll_s=0``: each sample's write wakes it). Each monitor is made
fresh for its run. Printed per mode: the real-time factor's median and range over the rounds
and its median ratios to the no-monitor run and to the do-nothing plugin's run of the same round
(the second leaves out the timing wrapper's own 1-2 us a tick); the monitor's own time in the
control thread per tick (every tick; the ticks that do monitor work: sampling, collecting a
verdict or running the classifier and, spread, its three feature stages, left out of that
figure until 2026-12-24), pooled over the rounds, and the ticks over 1 ms with the thread's CPU time in
them (``time.thread_time``: far less than the wall time means the thread was waiting or
preempted, not working); for the worker, the ticks that found a due verdict
not there yet and the oldest verdict. The verdict is due ``latency_s`` (5 ms) of simulated
time after its sample: at a real-time factor of 9 that is about 0.55 ms of wall time, so late
verdicts here say how fast the worker answers, not that a robot's loop (real-time factor 1)
would see them late.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np
from monitor_tick import TimedMonitor, _run
from script_errors import positive_float, positive_int, run_main

from controller.plugins import Tick
from robots import load_spec
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.capture_point_reflex import CapturePointReflex
from safety_monitor.runtime.monitor import FallMonitor, MonitorConfig
from safety_monitor.runtime.monitor_process import ProcessMonitor
from safety_monitor.runtime.predictor_files import load_predictor
from safety_monitor.runtime.verdict import FallAlarm


class IdlePlugin:
    """A plugin that does nothing, timed like the monitors: its slowest ticks are the host's
    (preemption, interrupts), the baseline for a monitor tick's max."""

    name = "idle"
    inferences = 0
    alarm = None

    def wants_state(self, time_s: float) -> bool:
        return False

    def on_tick(self, tick: Tick) -> None:
        return None


class WithReflex:
    """FallMonitor and the capture-point reflex, timed as one plugin (the reflex reads the full
    state every tick: its building is in the time)."""

    name = "fall-monitor+reflex"

    def __init__(self, monitor: FallMonitor, reflex: CapturePointReflex) -> None:
        self.monitor, self.reflex = monitor, reflex

    @property
    def inferences(self) -> int:
        return self.monitor.inferences

    @property
    def alarm(self) -> FallAlarm | None:
        """The monitor's alarm (the reflex's is its own: TimedMonitor tells the monitor's apart)."""
        return self.monitor.alarm

    def wants_state(self, time_s: float) -> bool:
        return self.monitor.wants_state(time_s)

    def on_tick(self, tick: Tick) -> None:
        self.monitor.on_tick(tick)
        self.reflex.on_tick(tick)


Monitor = FallMonitor | ProcessMonitor | IdlePlugin | WithReflex


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", default=str(pretrained_dir("talos")))
    parser.add_argument("--rounds", type=positive_int, default=5)
    parser.add_argument("--seconds", type=positive_float, default=4.0)
    parser.add_argument("--rate", type=positive_float, default=500.0, help="controller and plugin rate [Hz]")
    parser.add_argument("--solver", default="daqp", help="the controller's QP solver: osqp or daqp")
    parser.add_argument("--severity", type=float, default=0.5, help="abrupt push at 1 s over the threshold")
    parser.add_argument(
        "--no-sole-release",
        dest="sole_release",
        action="store_false",
        help="run the loop without the standing QP's sole release (every simulation of the library carries it)",
    )
    args = parser.parse_args()
    spec = load_spec(load_predictor(args.model).robot)  # the loop is the model's robot
    modes: dict[str, Callable[[], Monitor] | None] = {
        "no monitor": None,
        **({"no monitor, no sole release": None} if args.sole_release else {}),
        "a plugin that does nothing": IdlePlugin,
        "FallMonitor, in the thread": lambda: FallMonitor(args.model, spec),
        "FallMonitor, spread_sample": lambda: FallMonitor(args.model, spec, MonitorConfig(spread_sample=True)),
        "FallMonitor + CapturePointReflex": lambda: WithReflex(FallMonitor(args.model, spec), CapturePointReflex(spec)),
        "FallMonitor + reflex every 10 ms": lambda: WithReflex(
            FallMonitor(args.model, spec), CapturePointReflex(spec, period_s=0.01)
        ),
        "ProcessMonitor, worker polls (0.5 ms)": lambda: ProcessMonitor(args.model, spec, worker_poll_s=0.0005),
        "ProcessMonitor, worker woken (poll 0)": lambda: ProcessMonitor(args.model, spec, worker_poll_s=0.0),
    }
    rtf: dict[str, list[float]] = {name: [] for name in modes}
    ticks: dict[str, list[tuple[str, float, float]]] = {name: [] for name in modes}
    late: dict[str, list[tuple[int, float]]] = {name: [] for name in modes}
    names = list(modes)
    for k in range(args.rounds):
        turned = names[k % len(names) :] + names[: k % len(names)]
        for name in turned if k % 2 == 0 else turned[::-1]:
            make = modes[name]
            monitor = make() if make is not None else None
            timed = TimedMonitor(monitor, cpu_time=True) if monitor is not None else None
            plugins = [timed] if timed is not None else []
            release = args.sole_release and name != "no monitor, no sole release"
            rtf[name].append(_run(spec, plugins, args.seconds, args.rate, args.severity, args.solver, release))
            if timed is not None:
                ticks[name] += list(zip(timed.kind, timed.monitor_us, timed.monitor_cpu_us, strict=True))
            if isinstance(monitor, ProcessMonitor):
                monitor.close()
                late[name].append((monitor.late_ticks, monitor.max_verdict_age_s))
    base = np.array(rtf["no monitor"])
    idle = np.array(rtf["a plugin that does nothing"])
    print(
        f"{spec.name}, {args.seconds:g} s at {args.rate:g} Hz ({args.solver}), safe abrupt push of {args.severity:g}x "
        f"the threshold; {args.rounds} rounds, the modes' order turned each round; the loop "
        + ("with the sole release (but the second mode)" if args.sole_release else "without the sole release")
    )
    print(
        f"{'mode':<40} {'RTF median':>10} {'RTF range':>13} {'ratio':>6} {'/ idle':>6}   "
        "monitor in the control thread [us]"
    )
    for name in modes:
        r = np.array(rtf[name])
        line = (
            f"{name:<40} {np.median(r):>9.2f}x {r.min():>5.2f}-{r.max():>5.2f}x {np.median(r / base):>6.2f} "
            f"{np.median(r / idle):>6.2f}"
        )
        if ticks[name]:
            kind = np.array([k for k, _, _ in ticks[name]])
            us = np.array([t for _, t, _ in ticks[name]])
            cpu = np.array([c for _, _, c in ticks[name]])
            work = us[kind != "other"]  # every tick that does monitor work (spread: its five)
            line += (
                f"   every tick p50 {np.percentile(us, 50):5.1f} p99 {np.percentile(us, 99):6.1f} max {us.max():6.1f}"
                f", over 1 ms {int((us > 1000).sum())} of {len(us)}"
            )
            if (us > 1000).any():
                line += f" (the thread's CPU time in them at most {cpu[us > 1000].max():.0f} us)"
            if len(work):
                p50, p99 = np.percentile(work, [50, 99])
                line += f"; work ticks (sampling, verdict; spread: its stages) p50 {p50:5.1f} p99 {p99:6.1f}"
        if late[name]:
            n = sum(k for k, _ in late[name])
            line += f"; late ticks {n}, oldest verdict {max(a for _, a in late[name]) * 1e3:.0f} ms (simulated)"
        print(line)
    print("real-time factor per round:")
    for name in modes:
        print(f"  {name:<38} " + " ".join(f"{x:.2f}" for x in rtf[name]))


if __name__ == "__main__":
    run_main(main)

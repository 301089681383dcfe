"""Cost of the online fall monitor per control tick, and the real-time factor with it, side by side.

Run: python benchmarks/monitor_tick.py [--model models/talos] [--seconds 4]
The loop (plant 1 kHz, controller 500 Hz) runs twice on the same push: without the monitor and
with it as a plugin. The monitor's own time is measured around its on_tick (state building
included), split into sampling ticks (40 Hz: features + inference) and the others.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.plugins import Tick
from controller.standing_qp import StandingQP
from robots import load_spec
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from safety_monitor.calibration import threshold_n
from safety_monitor.monitor import FallMonitor
from safety_monitor.simulate import make_push


class TimedMonitor:
    """Wraps the monitor plugin and times each call."""

    name = "timed-fall-monitor"

    def __init__(self, monitor: FallMonitor) -> None:
        self.monitor = monitor
        self.all_us: list[float] = []
        self.sampling_us: list[float] = []

    def on_tick(self, tick: Tick) -> None:
        samples = self.monitor.samples
        t = time.perf_counter()
        self.monitor.on_tick(tick)
        elapsed = (time.perf_counter() - t) * 1e6
        self.all_us.append(elapsed)
        if self.monitor.samples != samples:
            self.sampling_us.append(elapsed)


def _run(spec, plugins, seconds: float) -> float:  # type: ignore[no-untyped-def]
    scene = build_scene(spec)
    controller = StandingQP(spec, gains_for(spec.name))
    loop = ControlLoop(scene, controller, plugins=plugins)
    loop.reset(standing_configuration(spec, controller.model))
    push = make_push(spec, "abrupt", 1.5 * threshold_n(spec.name, "abrupt"), 1.0)
    torso = scene.torso_body_id
    start = time.perf_counter()
    loop.run(seconds, lambda t: (torso, push.force(t)) if push.start_s <= t < push.end_s else None)
    return seconds / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", default="models/talos")
    parser.add_argument("--seconds", type=float, default=4.0)
    args = parser.parse_args()
    spec = load_spec("talos")
    timed = TimedMonitor(FallMonitor(args.model, spec))
    rtf_without = _run(spec, [], args.seconds)
    rtf_with = _run(spec, [timed], args.seconds)
    all_us, sampling_us = np.array(timed.all_us), np.array(timed.sampling_us)

    def pcts(a: np.ndarray) -> str:
        return f"p50 {np.percentile(a, 50):7.1f} us   p99 {np.percentile(a, 99):7.1f} us"

    print(f"talos, {args.seconds:.1f} s with a push at 1.5x the abrupt threshold; alarm: {timed.monitor.alarm}")
    print(f"  monitor, every tick ({len(all_us)})         {pcts(all_us)}")
    print(f"  monitor, sampling ticks ({len(sampling_us)})     {pcts(sampling_us)}")
    print(f"  real-time factor: plant + controller {rtf_without:.2f}x, plant + controller + monitor {rtf_with:.2f}x")


if __name__ == "__main__":
    main()

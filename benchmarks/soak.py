"""Soak: hours of simulated standing in the hardware-like domain, the fall monitor in the loop.

Run: python benchmarks/soak.py [--robot talos] [--minutes 60] [--seed 0] [--push-min 0.2]
     [--push-max 0.5] [--json FILE]

One plant randomised as in the hardware-like data sets (link masses and CoMs +-10 %, friction,
torque noise), the controller and the monitor on the state estimator (simulated IMU, encoders,
F/T with noise, bias walks and 2 ms latency), and every 4-8 s a small abrupt push on the torso
(``--push-min`` to ``--push-max`` x the measured threshold at a random azimuth). Every seeded
draw is reproducible. Reported each ``--report-minutes`` and at the end: false alarms (an alarm
with no fall within 3 s; the monitor is reset after each alarm), the monitor's degraded inputs,
solver failures, falls, how far the feet have slid and the stance width, and the process's
resident memory (the loop's per-tick record is cleared each simulated minute, as a long-running
embedding would). A fall ends the soak: it is reported with the push before it and how long
before the fall the monitor alarmed.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import sys
import time
from pathlib import Path

import numpy as np
from script_errors import non_negative_int, positive_float, run_main

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.plugins import Tick
from controller.standing_qp import StandingQP
from controller.state_source import EstimatedState
from robots import load_spec
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.domain import HardwareLikeConfig, NoisyActuators, randomised_scene
from safety_monitor.data.simulate import make_push
from safety_monitor.pretrained import default_predictor
from safety_monitor.runtime.monitor import FallMonitor


def rss_mb() -> float:
    """Resident memory now [MB] (Linux /proc; elsewhere the peak from getrusage)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class AlarmCounter:
    """After the monitor: counts its alarms (each one false here) and resets it to go on."""

    name = "alarm-counter"

    def __init__(self, monitor: FallMonitor) -> None:
        self.monitor = monitor
        self.alarms: list[float] = []

    def on_tick(self, tick: Tick) -> None:
        if self.monitor.alarm is not None:
            self.alarms.append(self.monitor.alarm.time_s)
            self.monitor.reset()


def false_alarms(alarms: list[float], fell_at: float | None) -> int:
    """Alarms with no fall within 3 s after them."""
    return sum(1 for a in alarms if fell_at is None or a < fell_at - 3.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--minutes", type=positive_float, default=60.0, help="simulated time [min]")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--report-minutes", type=positive_float, default=5.0)
    parser.add_argument(
        "--push-min", type=positive_float, default=0.2, help="smallest push, x the threshold at its azimuth"
    )
    parser.add_argument(
        "--push-max", type=positive_float, default=0.5, help="largest push, x the threshold at its azimuth"
    )
    parser.add_argument("--json", default=None, help="write the final figures here")
    args = parser.parse_args()
    if args.push_min > args.push_max:  # NumPy's uniform drew from [max, min] with a bare ValueError
        parser.error(f"--push-min ({args.push_min:g}) is over --push-max ({args.push_max:g})")
    spec = load_spec(args.robot)
    config = HardwareLikeConfig()
    plant, actuator, sensor, pushes_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(args.seed).spawn(4))
    scene, domain = randomised_scene(build_scene(spec), config, plant)
    controller = StandingQP(spec, gains_for(spec.name))
    model = default_predictor(spec.name, "estimated")
    if model is None:
        sys.exit(f"no shipped model for {spec.name}")
    monitor = FallMonitor(model, spec)
    counter = AlarmCounter(monitor)
    loop = ControlLoop(
        scene,
        controller,
        plugins=(monitor, counter),
        actuators=NoisyActuators(config, actuator),
        state_source=EstimatedState(scene, config.sensors, sensor, track_errors=False),
    )
    loop.reset(standing_configuration(spec, controller.model))

    total_s = 60.0 * args.minutes
    pushes = []
    t = 3.0
    while t < total_s:
        azimuth = float(pushes_rng.uniform(0.0, 360.0))
        scale = float(pushes_rng.uniform(args.push_min, args.push_max))
        pushes.append(make_push(spec, "abrupt", scale * threshold_n(spec.name, "abrupt", azimuth), t, azimuth))
        t += float(pushes_rng.uniform(4.0, 8.0))
    torso = scene.torso_body_id
    cursor = [0]

    def disturbance(time_s: float) -> tuple[int, np.ndarray] | None:
        k = cursor[0]
        while k < len(pushes) and pushes[k].end_s <= time_s:
            k += 1
        cursor[0] = k
        if k < len(pushes) and pushes[k].start_s <= time_s:
            return torso, pushes[k].force(time_s)
        return None

    print(
        f"{spec.name}, hardware-like plant (mass x{domain['mass_scale_total']:.3f}, friction "
        f"{domain['friction']:.2f}), estimated state, monitor {Path(model).name}; {len(pushes)} pushes over "
        f"{args.minutes:g} simulated min",
        flush=True,
    )
    columns = ("simulated [min]", "wall [s]", "real-time factor", "RSS [MB]", "false alarms", "degraded inputs")
    print("| " + " | ".join((*columns, "solver failures", "falls", "feet slid [m]", "stance width [m]")) + " |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    start_rss, start_wall = rss_mb(), time.perf_counter()
    soles = list(scene.sole_geom_ids)
    soles_at_start = loop.data.geom_xpos[soles].copy()
    fell_at: float | None = None
    simulated = 0.0
    next_report = 60.0 * args.report_minutes
    rows = []
    while simulated < total_s - 1e-9 and fell_at is None:
        chunk = min(60.0, total_s - simulated)
        loop.run(chunk, disturbance)
        simulated += chunk
        heights = np.asarray(loop.record.com_height_m)
        if heights.min() < spec.fall_height_m:
            fell_at = loop.record.time_s[int(np.argmax(heights < spec.fall_height_m))]  # the first tick under
        loop.record.clear()

        if simulated + 1e-9 >= next_report or simulated >= total_s - 1e-9 or fell_at is not None:
            next_report += 60.0 * args.report_minutes
            wall = time.perf_counter() - start_wall
            row = {
                "simulated_min": simulated / 60.0,
                "wall_s": wall,
                "real_time_factor": simulated / wall,
                "rss_mb": rss_mb(),
                "false_alarms": false_alarms(counter.alarms, fell_at),
                "degraded_inputs": int(sum(monitor.degraded.values())),
                "solver_failures": loop.counters.solver_failures,
                "falls": int(fell_at is not None),
                # How far the feet have slid since the start, and the stance width now [m].
                "feet_moved_m": float(np.linalg.norm(loop.data.geom_xpos[soles] - soles_at_start, axis=1).max()),
                "stance_width_m": float(np.linalg.norm(np.diff(loop.data.geom_xpos[soles][:, :2], axis=0))),
            }
            rows.append(row)
            print(
                f"| {row['simulated_min']:.0f} | {wall:.0f} | {row['real_time_factor']:.2f} | {row['rss_mb']:.0f} | "
                f"{row['false_alarms']} | {row['degraded_inputs']} | {row['solver_failures']} | {row['falls']} | "
                f"{row['feet_moved_m']:.3f} | {row['stance_width_m']:.3f} |",
                flush=True,
            )
    true_alarm = next((a for a in counter.alarms if fell_at is not None and fell_at - 3.0 <= a <= fell_at), None)
    last_push = next((p for p in reversed(pushes) if fell_at is not None and p.start_s <= fell_at), None)
    summary = {
        "robot": spec.name,
        "fall": None
        if fell_at is None or last_push is None
        else {
            "time_s": fell_at,
            "last_push": {
                "start_s": last_push.start_s,
                "force_n": last_push.force_n,
                "direction_deg": last_push.direction_deg,
                "of_threshold": last_push.force_n / threshold_n(spec.name, "abrupt", last_push.direction_deg),
            },
            "alarm_lead_s": None if true_alarm is None else fell_at - true_alarm,
        },
        "seed": args.seed,
        "minutes": args.minutes,
        "pushes": len(pushes),
        "rss_start_mb": start_rss,
        "rss_end_mb": rss_mb(),
        "false_alarms": false_alarms(counter.alarms, fell_at),
        "alarm_times_s": counter.alarms[:50],
        "degraded": dict(monitor.degraded),
        "fell_at_s": None if fell_at is None or math.isnan(fell_at) else fell_at,
        "rows": rows,
    }
    print(
        f"RSS {summary['rss_start_mb']:.0f} MB at the start, {summary['rss_end_mb']:.0f} MB at the end; "
        f"false alarms {false_alarms(counter.alarms, fell_at)}; degraded {dict(monitor.degraded)}; "
        f"fall {summary['fall']}"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    run_main(main)

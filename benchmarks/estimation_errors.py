"""Estimation errors of the state estimator in the loop: standing, during safe pushes, during
falls up to the alarm (or the fall where none came).

    python benchmarks/estimation_errors.py --robot talos --count 10 [--seed 0]

Each run stands the robot under the QP on the estimate (hardware-like sensors, their noise drawn
from the run's seed) with the shipped monitor watching, pushes it once (azimuth uniform in
[0, 360) deg, abrupt or incipient in turn) at 0.3-0.9x the push-recovery threshold (safe) or
1.1-1.6x (falls), and compares the estimate with the simulator's truth every tick. Prints RMS and
max over all ticks of each phase: base orientation [rad], base linear velocity [m/s], CoM position
[m] and velocity [m/s] (norms of the error vectors; the CoM is the nominal Pinocchio model's on
both sides, so a randomised plant's model error is not in it). No timing: any machine gives the
same figures.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from script_errors import non_negative_int, positive_int, run_main

from controller.state_source import EstimatedState, EstimationErrors
from robots import load_spec
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.simulate import fault_start_s, make_push, simulate_push
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.monitor import FallMonitor
from safety_monitor.runtime.predictor_files import load_predictor

NAMES = ("base_orientation_rad", "base_velocity_mps", "com_position_m", "com_velocity_mps")


def _collect(errors: EstimationErrors, start_s: float, end_s: float, into: dict[str, list[float]]) -> None:
    times = np.asarray(errors.time_s)
    mask = (times >= start_s) & (times < end_s)
    for name in NAMES:
        into[name].extend(np.asarray(getattr(errors, name))[mask].tolist())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--count", type=positive_int, default=10, help="safe pushes and falls each")
    parser.add_argument("--seed", type=non_negative_int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    spec = load_spec(args.robot)
    predictor = load_predictor(pretrained_dir(args.robot), robot=spec.name)
    rng = np.random.default_rng(args.seed)
    phases: dict[str, dict[str, list[float]]] = {p: {n: [] for n in NAMES} for p in ("standing", "safe", "fall")}
    runs = {"safe": 0, "fall": 0, "fell": 0, "alarmed": 0}
    for k in range(2 * args.count):
        unsafe = k % 2 == 1
        fault = ("abrupt", "incipient")[(k // 2) % 2]
        azimuth = float(rng.uniform(0.0, 360.0))
        severity = float(rng.uniform(1.1, 1.6) if unsafe else rng.uniform(0.3, 0.9))
        seed = int(rng.integers(0, 2**31 - 1))
        start = fault_start_s(seed)
        push = make_push(spec, fault, severity * threshold_n(spec.name, fault, azimuth), start, azimuth)
        monitor = FallMonitor(predictor, spec)
        _, loop = simulate_push(spec, push, plugins=(monitor,), state="estimated", seed=seed)
        source = loop.state_source
        assert isinstance(source, EstimatedState)
        _collect(source.errors, 0.5, start, phases["standing"])
        end = loop.data.time
        fell = any(h < spec.fall_height_m for h in loop.record.com_height_m)
        if unsafe:
            runs["fall"] += 1
            runs["fell"] += int(fell)
            if monitor.alarm is not None:
                runs["alarmed"] += 1
                end = monitor.alarm.time_s
            elif fell:
                end = next(
                    t
                    for t, h in zip(loop.record.time_s, loop.record.com_height_m, strict=True)
                    if h < spec.fall_height_m
                )
            _collect(source.errors, start, end, phases["fall"])
        else:
            runs["safe"] += 1
            _collect(source.errors, start, end, phases["safe"])
    table = {
        phase: {
            **{f"{n}_rms": float(np.sqrt(np.mean(np.square(v)))) for n, v in values.items()},
            **{f"{n}_max": float(np.max(v)) for n, v in values.items()},
            "ticks": len(values["base_velocity_mps"]),
        }
        for phase, values in phases.items()
        if values["base_velocity_mps"]
    }
    if args.json:
        print(json.dumps({"robot": spec.name, "runs": runs, "phases": table}))
        return
    print(f"{spec.name}: {runs}")
    print(
        "| phase | ticks | base orientation RMS / max [rad] | base velocity RMS / max [m/s] "
        "| CoM position RMS / max [m] | CoM velocity RMS / max [m/s] |"
    )
    print("|---|---|---|---|---|---|")
    for phase, row in table.items():
        cells = " | ".join(f"{row[n + '_rms']:.4f} / {row[n + '_max']:.4f}" for n in NAMES)
        print(f"| {phase} | {row['ticks']} | {cells} |")


if __name__ == "__main__":
    run_main(main)

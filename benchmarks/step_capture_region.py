"""Which lateral pushes one sideways step can catch: the study's outcomes against a pendulum's reach.

Run: python benchmarks/step_capture_region.py RUNS.jsonl [RUNS.jsonl ...] [--fallback step]
Each file is the per-run record of a fallback study (``safety-monitor fallbacks ... --runs
FILE``), say one with ``--trigger monitor`` and one with ``--trigger onset``. For each abrupt
push within 45 deg of +-90 deg that fell without a fallback, a linear inverted pendulum (the
robot's mass and standing CoM height, omega = sqrt(g / z)) estimates how far the capture point
stands from the stance sole when a sideways step lands:

    d = (w + F |sin(azimuth)| tau / (m omega)) e^(omega T)

w: half the distance between the standing soles [m]; F tau / m: the push's lateral velocity
change (force [N], its duration tau [s]); T: the step's swing duration [s]; the step starting as
the push ends. One step that lands no further than the reach limit (``StepLimits.max_width_m``)
from the stance sole can hold it only while d stays within that limit plus half a sole; the script
prints, per band of d, how many of the pushes each file's fallback saved.

Then what further steps can add when the legs may not cross (a side-shuffle: the trailing foot
steps in to ``min_width_m`` of the landed one, then the landed one steps out again by
``max_width_m``), in the same pendulum with the ZMP on the soles: let e be the capture point's
distance past the landed sole's outer edge at the first touchdown. While the landed sole stands
(the settle, the trailing foot's swing, the next settle) the ZMP can be no further out than that
edge, so e grows by e^(omega (T + 2 s)) (s: ``settle_s``); then the trailing sole alone stands,
``min_width_m`` further in, and the outer foot's swing lands ``max_width_m`` further out:

    e' = (e e^(omega (T + 2 s)) + min_width) e^(omega T) - max_width

One such pair of steps catches e up to (max_width - min_width e^(omega T)) / e^(omega (2 T + 2 s));
any number of them, up to the fixed point (max_width - min_width e^(omega T)) / (e^(omega (2 T +
2 s)) - 1). Past it no non-crossing sequence of steps holds the push in this model, whatever the
trigger (the hip strategy, the upper body's angular momentum, adds a little the pendulum does not
have). The script prints both bounds, for the robot's settle time and for none, and how many of
the files' lateral pushes lie beyond them.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
from script_errors import positive_float, run_main
from study_runs import read_runs

from controller.step_fallback import STEP_CONFIGS, STEP_LIMITS, StepConfig
from models.capture_point import natural_frequency
from robots import load_spec
from robots.pinocchio_model import build_pinocchio_model, robot_mass_kg, standing_configuration
from safety_monitor.data.faults import ABRUPT_DURATION_S


def _standing_geometry(robot: str) -> tuple[float, float, float]:
    """(mass [kg], standing CoM height [m], half the soles' distance [m])."""
    spec = load_spec(robot)
    model = build_pinocchio_model(spec)
    data = model.createData()
    q = standing_configuration(spec, model)
    com = pin.centerOfMass(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    left, right = (data.oMf[model.getFrameId(sole.frame)].translation for sole in spec.soles)
    return robot_mass_kg(spec), float(com[2]), float(np.linalg.norm(left[:2] - right[:2]) / 2)


def shuffle_bounds(
    omega: float, swing_s: float, settle_s: float, min_width_m: float, max_width_m: float
) -> tuple[float, float]:
    """How far past the landed sole's outer edge [m] the capture point may be at the first
    touchdown for one more pair of non-crossing steps to hold it, and for any number of pairs
    (the recursion's fixed point); see the module doc. Negative when the shuffle cannot gain."""
    grow = math.exp(omega * (2 * swing_s + 2 * settle_s))  # the landed sole's stance, then the trailing one's
    gain = max_width_m - min_width_m * math.exp(omega * swing_s)
    return gain / grow, gain / (grow - 1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="JSON Lines files written by `safety-monitor fallbacks --runs`")
    parser.add_argument("--fallback", default="step")
    parser.add_argument("--band-m", type=positive_float, default=0.05, help="width of a band of d [m]")
    args = parser.parse_args()

    for path in map(Path, args.runs):
        if not path.is_file():
            parser.error(f"{path} is {'a folder' if path.is_dir() else 'no such file'}: give the JSON Lines file")
    files = [read_runs(Path(p)) for p in args.runs]
    robots = {row["robot"] for rows in files for row in rows}
    if len(robots) != 1:
        raise SystemExit(f"the files hold runs of {sorted(robots)}: give one robot's studies")
    robot = robots.pop()
    mass, height, half_width = _standing_geometry(robot)
    omega = natural_frequency(height)
    swing_s = STEP_CONFIGS.get(robot, StepConfig()).swing_s
    reach = STEP_LIMITS[robot].max_width_m
    sole_half = load_spec(robot).soles[0].width_m / 2
    print(
        f"{robot}: mass {mass:.2f} kg, CoM height {height:.3f} m (omega {omega:.2f} 1/s), soles "
        f"+-{half_width:.3f} m apart, push {ABRUPT_DURATION_S} s, swing {swing_s} s, reach {reach:.2f} m "
        f"+ half a sole {sole_half:.3f} m"
    )

    def estimate(row: dict[str, object]) -> float:
        lateral = abs(math.sin(math.radians(float(row["direction_deg"]))))  # type: ignore[arg-type]
        dv = float(row["force_n"]) * lateral * ABRUPT_DURATION_S / mass  # type: ignore[arg-type]
        return (half_width + dv / omega) * math.exp(omega * swing_s)

    outcomes: dict[tuple[int, float], bool] = {}  # (file, seed) -> recovered
    ds: dict[float, float] = {}
    for i, rows in enumerate(files):
        for row in rows:
            azimuth = float(row["direction_deg"]) % 360.0
            lateral = abs(azimuth - 90.0) <= 45.0 or abs(azimuth - 270.0) <= 45.0
            if row["fault"] != "abrupt" or row["fallback"] != args.fallback or not row["would_fall"] or not lateral:
                continue
            outcomes[(i, row["seed"])] = bool(row["recovered"])
            ds[row["seed"]] = estimate(row)
    if not ds:
        raise SystemExit(f"no lateral abrupt would-fall runs with fallback {args.fallback!r} in the files")
    names = [Path(p).name for p in args.runs]
    print()
    print("| d at touchdown [m] | pushes | " + " | ".join(f"recovered, {n}" for n in names) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in names) + " |")
    low = math.floor(min(ds.values()) / args.band_m) * args.band_m
    while low <= max(ds.values()):
        seeds = [s for s, d in ds.items() if low <= d < low + args.band_m]
        if seeds:
            cells = []
            for i in range(len(files)):
                ran = [outcomes[(i, s)] for s in seeds if (i, s) in outcomes]
                cells.append(f"{sum(ran)} / {len(ran)}")
            print(f"| {low:.2f}-{low + args.band_m:.2f} | {len(seeds)} | " + " | ".join(cells) + " |")
        low += args.band_m
    config, limits = STEP_CONFIGS.get(robot, StepConfig()), STEP_LIMITS[robot]
    one_step = reach + sole_half
    print()
    print(
        f"one step holds d up to {one_step:.3f} m; with a side-shuffle (min width {limits.min_width_m:.2f} m, "
        f"swing {swing_s} s):"
    )
    for settle_s in (config.settle_s, 0.0):
        pair, limit = shuffle_bounds(omega, swing_s, settle_s, limits.min_width_m, reach)
        beyond = sum(d > one_step + limit for d in ds.values())
        print(
            f"  settle {settle_s:.2f} s: one more pair of steps holds e up to {pair * 100:.1f} cm, any number "
            f"{limit * 100:.1f} cm (d up to {one_step + limit:.3f} m); {beyond} of the {len(ds)} lateral "
            f"pushes lie beyond"
        )
    for i, name in enumerate(names):
        saved = [ds[s] for (j, s), ok in outcomes.items() if j == i and ok]
        lost = [ds[s] for (j, s), ok in outcomes.items() if j == i and not ok]
        print(
            f"{name}: largest d saved {max(saved, default=float('nan')):.3f} m, "
            f"smallest d lost {min(lost, default=float('nan')):.3f} m"
        )


if __name__ == "__main__":
    run_main(main)

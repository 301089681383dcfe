"""Push-recovery thresholds: the smallest push that makes the standing robot fall, by bisection.

For the abrupt fault the searched force is the 0.075 s impulse's amplitude; for the incipient
fault it is the trapezoid's plateau (fixed slope, plateau held 1 s). :func:`threshold_map`
measures both for every link the protocol pushes at every azimuth of a grid (8 = every 45 deg);
these brackets calibrate the fault ranges of the dataset (:mod:`safety_monitor.data.calibration`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from robots import load_spec
from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_integer, is_number
from robots.pinocchio_model import robot_mass_kg
from robots.scene import build_scene
from robots.spec import RobotSpec, check_spec
from safety_monitor.data.runner import body_id
from safety_monitor.data.simulate import make_push, simulate_push
from safety_monitor.data.states import check_state
from safety_monitor.progress import progress_bar

PUSH_START_S = 1.0
# The bracket search steps the force by this factor from the first guess until one push stands
# and one falls, then bisects.
_STEP = 1.3


@dataclass(frozen=True)
class Threshold:
    """Bracket of the fall threshold [N]: ``survived_n`` stood, ``fell_n`` fell."""

    robot: str
    fault: str
    direction_deg: float
    survived_n: float
    fell_n: float
    simulations: int
    body: str | None = None  # None: the torso

    @property
    def threshold_n(self) -> float:
        return 0.5 * (self.survived_n + self.fell_n)


def falls(
    spec: RobotSpec, fault: str, force_n: float, direction_deg: float, body: str | None = None, state: str = "true"
) -> bool:
    """Whether the push falls the robot; on ``state="estimated"`` the sensor noise is seed 0's
    (the same for every force: the bisection compares like with like)."""
    push = make_push(spec, fault, force_n, PUSH_START_S, direction_deg, body)
    result, _ = simulate_push(spec, push, state=state, seed=0)
    return result.fell


def find_threshold(
    spec: RobotSpec,
    fault: str,
    direction_deg: float = 0.0,
    initial_n: float | None = None,
    tolerance: float = 0.02,
    max_force_n: float = 20000.0,
    body: str | None = None,
    state: str = "true",
) -> Threshold:
    """Step the force from ``initial_n`` by a factor 1.3 until one push stands and one falls,
    then bisect until the two are within ``tolerance`` (relative) of each other; the controller
    runs on ``state`` ("true" or "estimated")."""
    check_spec(spec)
    _check_tolerance(tolerance)
    if initial_n is not None and not (finite_float(initial_n) is not None and initial_n > 0):
        raise InvalidConfigError(f"initial_n must be a finite positive force [N], got {initial_n!r}", "initial_n")
    if finite_float(direction_deg) is None:
        raise InvalidConfigError(f"direction_deg must be a finite number [deg], got {direction_deg!r}", "direction_deg")
    if not (finite_float(max_force_n) is not None and max_force_n > 0):
        # NaN: "high > nan" never held, and a push that never falls was bisected up for ever.
        raise InvalidConfigError(f"max_force_n must be a finite positive force [N], got {max_force_n!r}", "max_force_n")
    runs = 0
    direction_deg = float(direction_deg)
    guess = float(initial_n) if initial_n is not None else (4.0 if fault == "abrupt" else 0.6) * robot_mass_kg(spec)

    def fell(force: float) -> bool:
        nonlocal runs
        runs += 1
        return falls(spec, fault, force, direction_deg, body, state)

    if fell(guess):
        low, high = guess / _STEP, guess
        while fell(low):
            high, low = low, low / _STEP
            if low < 1e-3:
                raise InvalidConfigError(f"{fault} push at {direction_deg:g} deg falls under 1 mN", "force")
    else:
        low, high = guess, guess * _STEP
        while not fell(high):
            low, high = high, high * _STEP
            if high > max_force_n:
                raise InvalidConfigError(f"no fall below {max_force_n} N", "max_force_n")
    while high - low > tolerance * high:
        middle = 0.5 * (low + high)
        if fell(middle):
            high = middle
        else:
            low = middle
    return Threshold(spec.name, fault, direction_deg, low, high, runs, body)


def push_recovery_thresholds(spec: RobotSpec, tolerance: float = 0.02) -> list[Threshold]:
    """Abrupt and incipient on the torso, forward and backward."""
    return [
        find_threshold(spec, fault, direction, tolerance=tolerance)
        for fault in ("abrupt", "incipient")
        for direction in (0.0, 180.0)
    ]


def _check_tolerance(tolerance: object) -> None:
    if not (is_number(tolerance) and 0 < tolerance < 1):
        raise InvalidConfigError(f"tolerance must be a number in (0, 1), got {tolerance!r}", "tolerance")


def azimuth_grid(count: int) -> tuple[float, ...]:
    """``count`` azimuths [deg] evenly spaced from 0 (8: every 45 deg)."""
    if not is_integer(count) or count < 1:
        raise InvalidConfigError("the azimuth count must be at least 1", "azimuths")
    return tuple(360.0 * k / count for k in range(count))


@dataclass(frozen=True)
class _SweepJob:
    robot: str
    fault: str
    body: str
    azimuths: tuple[float, ...]
    tolerance: float
    state: str = "true"


def _sweep(job: _SweepJob) -> list[Threshold]:
    """One link and fault around the grid; each azimuth starts from its neighbour's threshold."""
    spec = load_spec(job.robot)
    out: list[Threshold] = []
    guess: float | None = None
    for azimuth in job.azimuths:
        t = find_threshold(
            spec, job.fault, azimuth, initial_n=guess, tolerance=job.tolerance, body=job.body, state=job.state
        )
        out.append(t)
        guess = t.threshold_n
    return out


def threshold_map(
    spec: RobotSpec,
    azimuths: int = 8,
    links: Sequence[str] | None = None,
    faults: Sequence[str] = ("abrupt", "incipient"),
    tolerance: float = 0.02,
    workers: int = 1,
    progress: bool = True,
    state: str = "true",
) -> Iterator[Threshold]:
    """Thresholds of every (fault, link) at every azimuth of the grid, one sweep per (fault,
    link) spread over ``workers`` single-threaded processes; yields in (fault, link, azimuth)
    order. ``links``: default the spec's pushed links; ``progress``: a bar of sweeps on stderr.

    Every argument is checked when called, before any simulation (a generator's body runs at the
    first row: a misspelt second link was found after the first link's sweeps)."""
    check_spec(spec)
    for name, names in (("links", links), ("faults", faults)):
        if isinstance(names, str):  # "abrupt" read letter by letter
            raise InvalidConfigError(f"{name} must be a sequence of names, not the string {names!r}", name)
    chosen = tuple(links) if links else spec.pushed_links
    for fault in faults:
        if fault not in ("abrupt", "incipient"):
            raise InvalidConfigError(f"unknown fault {fault!r}; use abrupt or incipient", "fault")
    if not is_integer(workers) or workers <= 0:
        raise InvalidConfigError("workers must be a positive integer", "workers")
    _check_tolerance(tolerance)
    check_state(state)
    scene = build_scene(spec)
    for link in chosen:
        body_id(scene, link)  # an unknown link, the robot's bodies listed
    jobs = [_SweepJob(spec.name, f, link, azimuth_grid(azimuths), tolerance, state) for f in faults for link in chosen]
    return _sweeps(spec, jobs, workers, progress)


def _sweeps(spec: RobotSpec, jobs: list[_SweepJob], workers: int, progress: bool) -> Iterator[Threshold]:
    from safety_monitor.workers import worker_pool

    with progress_bar(len(jobs), f"thresholds {spec.name}", "sweep", progress) as bar:
        if workers == 1:
            for job in jobs:
                yield from _sweep(job)
                bar.update()
            return
        with worker_pool(min(workers, len(jobs))) as pool:
            for sweep in pool.map(_sweep, jobs):
                yield from sweep
                bar.update()


def calibration_literal(robot: str, thresholds: Sequence[Threshold], command: str) -> str:
    """The Python entry of :data:`safety_monitor.data.calibration.MEASURED_THRESHOLDS_N` for these
    thresholds, with the command that measured them."""
    lines = [f"    # {command}", f"    {robot!r}: {{"]
    for t in thresholds:
        body = t.body or load_spec(robot).torso_link
        # Stood rounded down and fell up, to 0.1 N: the bracket written holds what was measured
        # (rounded to the nearest, a stood could pass a force never tried, or the two meet).
        stood, fell = math.floor(t.survived_n * 10) / 10, math.ceil(t.fell_n * 10) / 10
        lines.append(f"        ({t.fault!r}, {body!r}, {t.direction_deg:.1f}): ({stood:.1f}, {fell:.1f}),")
    lines.append("    },")
    return "\n".join(lines)

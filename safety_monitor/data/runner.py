"""The one push runner: the standing QP in MuJoCo, pushes on their links, one fall rule.

Every simulation of the library goes through :func:`run_pushes`: data generation (episodes),
``simulate``, the scenarios with monitor and fallback, the threshold search. The rules are
:class:`RunRules`: a run lasts ``settle_s`` after the last push ends; a fall is the first control
tick with the CoM under the robot's ``fall_height_m``, and the run stops ``after_fall_s`` after it;
a robot still going down when the settling time is over (CoM under 95 % of its starting height,
sinking faster than 0.1 m/s, or moving sideways faster than 0.05 m/s) has no outcome yet and runs
on for up to ``undecided_s`` more.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from controller.gains import gains_for
from controller.loop import HOOK_ERRORS, ControlLoop
from controller.plugins import ActuatorModel, Fallback, Plugin, SensorModel, StateSource
from controller.sole_release import SoleRelease
from controller.standing_qp import StandingQP
from robots.errors import InvalidConfigError, InvalidStateError, SimulationDivergedError
from robots.numbers import finite_float
from robots.pinocchio_model import standing_configuration
from robots.scene import Scene, build_scene
from robots.spec import RobotSpec
from safety_monitor.data.faults import Push

SETTLE_S = 3.0
AFTER_FALL_S = 0.5
UNDECIDED_S = 3.0
# "Going down": CoM under this fraction of its height at the start (safe Talos episodes stay
# above 0.97) or sinking faster than SINKING_MPS over the last 20 ms.
DOWN_FRACTION = 0.95
SINKING_MPS = 0.1
# "Still moving": the CoM's horizontal speed over this. Settled safe episodes end under 0.025 m/s
# (99th percentile 0.003-0.007 m/s on the Talos and G1 sets); four Talos "safe" ones ended toppling
# sideways over a sole's edge at 0.13-0.35 m/s with the CoM height unchanged and the capture point
# 0.08-0.23 m outside the support polygon: the height rules alone called them safe.
MOVING_MPS = 0.05


@dataclass(frozen=True)
class RunRules:
    """When a push run ends [s]; see the module docstring."""

    settle_s: float = SETTLE_S
    after_fall_s: float = AFTER_FALL_S
    undecided_s: float = UNDECIDED_S

    def __post_init__(self) -> None:
        for name in ("settle_s", "after_fall_s", "undecided_s"):
            # inf was refused later as duration_s, 10**400 raised an OverflowError, "3" a TypeError.
            if not ((value := finite_float(getattr(self, name))) is not None and value >= 0):
                raise InvalidConfigError(
                    f"{name} must be a finite number >= 0 [s], got {getattr(self, name)!r:.40}", name
                )


def body_id(scene: Scene, name: str) -> int:
    """The MuJoCo id of the robot's body ``name``; a clear error naming the field when the robot
    has none (the world, id 0, is no robot body: a push on it moved nothing)."""
    index = int(mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, name))
    root = scene.model.body_rootid
    if index <= 0 or root[index] != root[scene.base_body_id]:
        names = sorted(
            n for b in range(1, scene.model.nbody) if (n := mujoco.mj_id2name(scene.model, mujoco.mjtObj.mjOBJ_BODY, b))
        )
        raise InvalidConfigError(f"robot has no body {name!r}; its bodies: {', '.join(names)}", "body")
    return index


class PushSchedule:
    """The loop's disturbance: each push on its body while it acts; ``force`` is the force
    applied at the last call [N] (zero between pushes), for recorders."""

    def __init__(self, pushes: Sequence[Push], bodies: Sequence[int]) -> None:
        self.pushes = tuple(pushes)
        self.bodies = tuple(bodies)
        self.force = np.zeros(3)

    def __call__(self, time_s: float) -> tuple[int, np.ndarray] | None:
        for push, body in zip(self.pushes, self.bodies, strict=True):
            if push.start_s <= time_s < push.end_s:
                self.force = push.force(time_s)
                return body, self.force
        self.force = np.zeros(3)
        return None


@dataclass
class PushRun:
    """What :func:`run_pushes` did: the loop (its record and counters), the outcome, the
    pushed bodies' names, and whether the run was extended because the robot was going down."""

    loop: ControlLoop
    schedule: PushSchedule
    body_names: tuple[str, ...]
    fell: bool
    fall_time_s: float | None
    extended: bool


# Past these the physics has blown up; no fall in our data sets comes near (joint speeds up to
# 128 rad/s, base speeds up to 4.8 m/s: models/plausibility.py).
MAX_SPEED = 1e3  # [m/s, rad/s], any component of qvel
MAX_HEIGHT_M = 50.0  # the base above the ground: flung into the air
_INSTABILITY = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQPOS)


def check_physics(data: mujoco.MjData, schedule: PushSchedule | None = None, time_s: float | None = None) -> None:
    """Raise :class:`SimulationDivergedError` once the simulation has blown up: MuJoCo's
    instability warnings (it then resets the state to the model's initial pose, which would
    read as a fall at the time of the reset), a non-finite or absurd velocity, a base flung up.
    ``time_s``: the last time known good (MuJoCo's reset sets ``data.time`` back to 0)."""
    when = data.time if time_s is None else time_s
    for warning in _INSTABILITY:
        if data.warning[warning].number > 0:
            name = mujoco.mjtWarning(warning).name.removeprefix("mjWARN_")
            _diverged(when, f"MuJoCo reports {name} (unstable integration)", schedule)
    speed = float(np.abs(data.qvel).max())
    if not speed < MAX_SPEED:
        _diverged(when, f"a velocity component of {speed:.3g} (over {MAX_SPEED:g})", schedule)
    if not float(data.qpos[2]) < MAX_HEIGHT_M:
        _diverged(when, f"the base at {float(data.qpos[2]):.3g} m height", schedule)


def _diverged(time_s: float, what: str, schedule: PushSchedule | None) -> None:
    # hypot: the norm of a 1e300 N push overflowed ("a push of inf N", and a NumPy warning).
    force = math.hypot(*(float(f) for f in schedule.force)) if schedule is not None else 0.0
    pushing = f" under a push of {force:.3g} N" if force > 0 else ""
    raise SimulationDivergedError(
        f"the simulation blew up at {time_s:.3f} s{pushing}: {what}; no outcome can be read from it. "
        "A push this strong is beyond what the physics integrates: use a smaller force",
        "force",
    )


def com_horizontal_speed_mps(loop: ControlLoop) -> float:
    """The plant's CoM speed in the ground plane now [m/s] (MuJoCo's subtree velocity of the base,
    from the current qpos and qvel: only kinematic quantities the next step recomputes are written)."""
    model, data = loop.scene.model, loop.data
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_comVel(model, data)
    mujoco.mj_subtreeVel(model, data)
    velocity = data.subtree_linvel[loop.scene.base_body_id]
    return math.hypot(float(velocity[0]), float(velocity[1]))


def going_down(loop: ControlLoop) -> bool:
    """Whether the CoM is low (under DOWN_FRACTION of its start), sinking (over SINKING_MPS) or
    still moving in the ground plane (over MOVING_MPS)."""
    heights = loop.record.com_height_m
    return heights[-1] < DOWN_FRACTION * heights[0] or still_moving(loop)


def still_moving(loop: ControlLoop) -> bool:
    """Whether the CoM is sinking (over SINKING_MPS over the last 20 ms) or moving in the ground
    plane (over MOVING_MPS): :func:`going_down` without its height rule, which a robot standing
    still but low (crouched, or squatting to recover) meets however long it waits."""
    heights, times = loop.record.com_height_m, loop.record.time_s
    back = next((k for k in range(len(times) - 1, -1, -1) if times[-1] - times[k] >= 0.02), 0)
    span = times[-1] - times[back]
    if span > 0 and (heights[back] - heights[-1]) / span > SINKING_MPS:
        return True
    return com_horizontal_speed_mps(loop) > MOVING_MPS


def run_pushes(
    spec: RobotSpec,
    pushes: Sequence[Push],
    *,
    default_body: str | None = None,
    rules: RunRules | None = None,
    duration_s: float | None = None,
    scene: Scene | None = None,
    sensors: SensorModel | None = None,
    actuators: ActuatorModel | None = None,
    state_source: StateSource | None = None,
    plugins: Sequence[Plugin] = (),
    fallback: Fallback | None = None,
    solver: str = "osqp",
    sole_release: bool = True,
    on_start: Callable[[ControlLoop, PushSchedule], None] | None = None,
    on_plant_step: Callable[[ControlLoop], None] | None = None,
) -> PushRun:
    """Stand ``spec`` under the standing QP and apply ``pushes`` (time order), each on its own
    ``body``, else on ``default_body`` (None: the torso), by :class:`RunRules`.

    ``duration_s``: run exactly this long instead (stopping after a fall all the same, never
    extended). ``scene``: a prepared scene (e.g. randomised), default the robot's own.
    ``sensors`` or ``state_source``: what the controller and plugins see (see ControlLoop).
    ``sole_release``: a :class:`~controller.sole_release.SoleRelease` before ``plugins`` (a sole
    the robot lifts leaves the QP's contacts; the data sets are made with it, a data set's
    protocol says so).
    ``on_start(loop, schedule)`` runs once after the reset (``schedule.force``: the force being
    applied, for recorders), ``on_plant_step(loop)`` after every plant step.
    """
    if not pushes:
        raise InvalidConfigError("at least one push is needed", "push")
    for k, p in enumerate(pushes):
        if not isinstance(p, Push):
            raise InvalidConfigError(f"push {k} is a {type(p).__name__}, not a Push", "push")
        if k and p.start_s < pushes[k - 1].end_s - 1e-9:
            # Out of order, the run ended after the list's last push (a later one never acted);
            # overlapping, the schedule applied the first alone.
            raise InvalidConfigError(
                f"push {k} starts at {p.start_s:.3f} s, before push {k - 1} ends ({pushes[k - 1].end_s:.3f} s): "
                "give the pushes in time order, one after the other",
                "push",
            )
    if duration_s is not None and not (finite_float(duration_s) is not None and duration_s > 0):
        raise InvalidConfigError(f"duration must be finite and positive [s], got {duration_s}", "duration")
    rules = rules or RunRules()
    scene = build_scene(spec) if scene is None else scene
    if isinstance(sole_release, np.bool_):
        sole_release = bool(sole_release)
    if not isinstance(sole_release, bool):
        raise InvalidConfigError(f"sole_release must be True or False, got {sole_release!r}", "sole_release")
    controller = StandingQP(spec, gains_for(spec.name), solver=solver)
    loop = ControlLoop(
        scene,
        controller,
        plugins=(SoleRelease(controller), *plugins) if sole_release else plugins,
        fallback=fallback,
        sensors=sensors,
        actuators=actuators,
        state_source=state_source,
    )
    loop.reset(standing_configuration(spec, controller.model))
    fallback_name = default_body if default_body is not None else spec.torso_link
    names = tuple(p.body if p.body is not None else fallback_name for p in pushes)
    schedule = PushSchedule(pushes, [body_id(scene, n) for n in names])
    fall: list[float] = []

    def stop(lp: ControlLoop) -> bool:
        check_physics(lp.data, schedule, lp.record.time_s[-1] if lp.record.time_s else None)
        if not fall and lp.record.com_height_m[-1] < spec.fall_height_m:
            fall.append(lp.record.time_s[-1])
        return bool(fall) and lp.data.time >= fall[0] + rules.after_fall_s

    if on_start is not None:
        on_start(loop, schedule)
    end = pushes[-1].end_s + rules.settle_s if duration_s is None else duration_s
    loop.run(end, schedule, stop, on_plant_step)
    # A robot still going down when the settling time is over has no outcome yet: a slow topple
    # (seen: CoM at 0.80 m of 0.88 m, sinking at 1.1-1.5 m/s, 3 s after an arm push) would be
    # called safe. It runs on until it falls or the extension is over.
    extended = duration_s is None and not fall and going_down(loop)
    if extended and rules.undecided_s > 0:
        loop.run(rules.undecided_s, schedule, stop, on_plant_step)
    counters = loop.counters
    if counters.state_errors or counters.actuator_errors:
        # The loop holds the command through a state that could not be read, or sends it past an
        # actuator model that raised: a robot going limp on them would be a push's fall here (a
        # data set's label, a scenario's outcome), so the run is refused with the first error.
        first = {k: v for k, v in counters.errors.items() if k in HOOK_ERRORS}
        raise InvalidStateError(
            f"the run's state or actuation failed on {counters.state_errors} and {counters.actuator_errors} ticks "
            f"({first}): its outcome is not the push's",
            "state_source" if counters.state_errors else "actuators",
        )
    return PushRun(loop, schedule, names, bool(fall), fall[0] if fall else None, extended)

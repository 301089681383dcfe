"""A push scenario with the fall monitor and a fallback in the loop: what ``simulate`` and ``demo`` run.

:class:`Scenario` names the push (fault type, force, direction, body, seed); :func:`run_scenario`
stands the robot under the QP in MuJoCo, pushes it, runs the :class:`~safety_monitor.runtime.monitor.FallMonitor`
as a loop plugin and hands the command to the fallback once it alarms. The result says whether
and when the robot fell, when the alarm came with what predicted lead time, when the first
non-foot body touched the ground and how fast the torso was then (impact severity), and what the
controller and the monitor cost per tick.

Fell: CoM height under the robot's ``fall_height_m`` (as in the data sets). Impact: the first
contact between the floor and a robot body other than the soles while the CoM is under
``IMPACT_HEIGHT_FRACTION`` of its standing height (a shin box grazing the floor while the robot
still stands is not an impact). Recovered: not fallen, no impact, and the CoM back above
``STANDING_HEIGHT_FRACTION`` of its standing height at the end (kneeling or sitting down is not a
recovery).
"""

from __future__ import annotations

import bisect
import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from controller.fallbacks import asked_threshold, make_fallback
from controller.loop import ControlLoop
from controller.plugins import Fallback, Plugin, Tick
from controller.state_source import EstimatedState
from robots import load_spec
from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_integer, is_number
from robots.scene import build_scene
from robots.spec import RobotSpec
from safety_monitor.data.calibration import threshold_n
from safety_monitor.data.faults import Push
from safety_monitor.data.protocol import FAULT_TYPES
from safety_monitor.data.runner import body_id, still_moving
from safety_monitor.data.states import check_state
from safety_monitor.runtime.capture_point_reflex import CapturePointReflex
from safety_monitor.runtime.monitor import FallMonitor, MonitorConfig
from safety_monitor.runtime.predictor import FallPredictor
from safety_monitor.runtime.predictor_files import load_predictor

if TYPE_CHECKING:
    from safety_monitor.runtime.monitor_process import ProcessMonitor
from safety_monitor.data.simulate import fault_start_s, make_push, simulate_push

IMPACT_HEIGHT_FRACTION = 0.75
STANDING_HEIGHT_FRACTION = 0.75
INTERMITTENT_GAP_S = 2.0  # between the end of the first push and the start of the second (the paper's)


@dataclass(frozen=True)
class Scenario:
    """One push test. ``force_n`` [N] is the (last) push's amplitude; an intermittent scenario
    first gives an abrupt push of ``first_force_n`` (default: half the robot's abrupt threshold)
    and, 2 s after it ends, an abrupt push of ``force_n``. ``body``: the pushed body (default:
    the torso). The onset is uniform in [1, 2] s, drawn from ``seed``."""

    robot: str
    fault: str
    force_n: float
    direction_deg: float = 0.0
    body: str | None = None
    seed: int = 0
    first_force_n: float | None = None
    duration_s: float | None = None
    state: str = "true"  # what the controller and monitor see: "true" or "estimated"

    def __post_init__(self) -> None:
        check_state(self.state)
        spec = load_spec(self.robot)  # an unknown robot: UnknownRobotError, field robot
        if self.body is not None:
            if not isinstance(self.body, str):
                raise InvalidConfigError(f"body must be a link's name, got {self.body!r}", "body")
            body_id(build_scene(spec), self.body)  # the runner's check, now rather than when run
        if self.fault not in FAULT_TYPES:
            raise InvalidConfigError(f"unknown fault {self.fault!r}; use one of {', '.join(FAULT_TYPES)}", "fault")
        for name, value in (
            ("force_n", self.force_n),
            ("direction_deg", self.direction_deg),
            ("first_force_n", self.first_force_n),
            ("duration_s", self.duration_s),
        ):
            if value is None and name in ("first_force_n", "duration_s"):
                continue
            if not (is_number(value) and np.isfinite(value)):
                raise InvalidConfigError(f"{name} must be a finite number, got {value!r}", name)
        if self.force_n < 0:
            raise InvalidConfigError("force_n must be a finite non-negative number [N]", "force_n")
        if self.first_force_n is not None and self.first_force_n < 0:
            raise InvalidConfigError("first_force_n must be a finite non-negative number [N]", "first_force_n")
        if self.first_force_n is not None and self.fault != "intermittent":  # it would be ignored
            raise InvalidConfigError(
                f"first_force_n is the first push of an intermittent fault; the {self.fault} fault has one push",
                "first_force_n",
            )
        if self.duration_s is not None and not self.duration_s > 0:
            raise InvalidConfigError("duration_s must be positive [s] (None: until the robot settles)", "duration_s")
        if not is_integer(self.seed) or self.seed < 0:
            raise InvalidConfigError(f"seed must be a non-negative integer, got {self.seed!r}", "seed")
        if self.duration_s is not None and not self.duration_s > (end_s := self.pushes(spec)[-1].end_s):
            # Refused now, not when a study that holds it runs: a run that ends before the push
            # has no outcome.
            raise InvalidConfigError(
                f"duration_s must outlast the last push, which ends at {end_s:.3f} s; got {self.duration_s} s",
                "duration_s",
            )

    def pushes(self, spec: RobotSpec) -> tuple[Push, ...]:
        start = fault_start_s(self.seed)
        if self.fault != "intermittent":
            return (make_push(spec, self.fault, self.force_n, start, self.direction_deg),)
        first_force = self.first_force_n
        if first_force is None:
            first_force = 0.5 * threshold_n(spec.name, "abrupt", self.direction_deg, self.body)
        first = make_push(spec, "abrupt", first_force, start, self.direction_deg)
        second = make_push(spec, "abrupt", self.force_n, first.end_s + INTERMITTENT_GAP_S, self.direction_deg)
        return (first, second)


def push_scenario(robot: str, fault: str, severity: float, **kwargs: object) -> Scenario:
    """A scenario whose (last) push is ``severity`` times the robot's measured push-recovery
    threshold for that fault type: under 1 the standing controller survives it, over 1 it falls
    (see :mod:`safety_monitor.data.calibration`). Intermittent scenarios scale the abrupt threshold."""
    number = is_number(severity)
    if not (number and np.isfinite(severity) and severity >= 0):
        raise InvalidConfigError("severity must be a finite non-negative number", "severity")
    if fault not in FAULT_TYPES:
        raise InvalidConfigError(f"unknown fault {fault!r}; use one of {', '.join(FAULT_TYPES)}", "fault")
    direction = kwargs.get("direction_deg", 0.0)
    if not (is_number(direction) and np.isfinite(direction)):
        raise InvalidConfigError(f"direction_deg must be a finite number [deg], got {direction!r}", "direction_deg")
    direction = float(direction)
    body = kwargs.get("body")
    threshold = push_threshold_n(robot, fault, direction, None if body is None else str(body))
    return Scenario(robot, fault, severity * threshold, **kwargs)  # type: ignore[arg-type]


def push_threshold_n(robot: str, fault: str, direction_deg: float, body: str | None) -> float:
    """The measured threshold [N] a scenario's (last) push is scaled to: intermittent scenarios
    scale the abrupt one."""
    return threshold_n(robot, "abrupt" if fault == "intermittent" else fault, direction_deg, body)


SETTLED_WINDOW_S = 0.25
SETTLED_M = 0.0025


def creeping(track: Sequence[tuple[float, float, float]]) -> bool:
    """Whether a run's CoM (``track``: time [s], x, y [m] in the ground plane) moved over
    ``SETTLED_M`` in its last ``SETTLED_WINDOW_S`` (0.01 m/s): not settled. The still-moving
    rule (0.05 m/s, which data generation's extension shares) let a slow fall through: a 300 N
    Talos push cut at 2.5 or 3.0 s, its CoM creeping forward at 0.02-0.04 m/s, read "recovered";
    it falls at 4.65 s."""
    if not track or track[-1][0] - track[0][0] < SETTLED_WINDOW_S:
        return False
    times = [t for t, _, _ in track]
    k = max(bisect.bisect_right(times, times[-1] - SETTLED_WINDOW_S + 1e-9) - 1, 0)
    (_, x0, y0), (_, x1, y1) = track[k], track[-1]
    return math.hypot(x1 - x0, y1 - y0) > SETTLED_M


@dataclass
class ScenarioResult:
    """What happened; times [s] from the start of the run, None where not applicable."""

    robot: str
    fault: str
    force_n: float
    direction_deg: float
    body: str
    seed: int
    fell: bool
    recovered: bool  # ends standing, nothing but its soles on the floor, not undecided
    fault_time_s: float
    fault_end_s: float
    fall_time_s: float | None
    alarm_time_s: float | None
    alarm_probability: float | None
    # The probability the monitor alarms at: the model's calibrated one, a caller's, or the eager one
    # a fallback asks for (``step``'s, off the model's false-alarm curve); None without a monitor.
    alarm_threshold: float | None
    predicted_lead_time_s: float | None
    predicted_interval: str | None
    true_lead_time_s: float | None
    response_time_s: float | None  # alarm - first push onset, as the offline evaluation counts it
    # alarm_time_s, alarm_probability, the predicted lead and alarm_reason are the monitor's alarm
    # (with no monitor, the time and reason of the alarm the loop acted on); alarm_source is the
    # plugin whose alarm the loop acted on, which may come first (the capture-point reflex).
    alarm_source: str | None
    alarm_reason: str | None  # the monitor's: "critical fault", or "critical fault: capture point"
    fallback: str
    fallback_triggered: bool
    fallback_time_s: float | None
    ground_contact_time_s: float | None
    ground_contact_body: str | None
    impact_torso_speed_mps: float | None
    # The furthest any limited joint went past its model range over the run [rad] (0: within),
    # and which (MuJoCo's joint limits are soft; the standing QP bounds no joint position, the
    # stepping QP's bounds are soft: controller.tasks.JointPositionLimits).
    joint_limit_excess_rad: float
    joint_limit_excess_joint: str | None
    min_com_height_m: float
    final_com_height_m: float
    controller_tick_us_p50: float
    controller_tick_us_p99: float
    monitor_update_us_p50: float | None
    monitor_update_us_p99: float | None
    monitor_status: str | None
    monitor_degraded: dict[str, int]
    solver_failures: int
    plugin_errors: int
    simulated_s: float
    wall_s: float
    state: str = "true"
    # The fallback's own failures: ticks whose engage() or command() raised or gave torques that
    # were not its robot's finite ones (the loop then sent the safe command), and the first one's
    # message; the ticks the fallback's command was sent. A fallback can be triggered and never
    # command (safety_monitor.testing's asserts refuse that).
    fallback_errors: int = 0
    fallback_error: str | None = None
    fallback_ticks: int = 0
    # The run ended at its duration_s, or at the end of the runner's one extension, with the
    # robot still sinking or moving: no outcome, so neither fell nor recovered (a longer
    # duration_s decides it). Standing still, even low, is decided.
    undecided: bool = False
    # On the estimate: its RMS errors against the simulator over the run (None on the true state).
    base_orientation_error_rms_rad: float | None = None
    base_velocity_error_rms_mps: float | None = None
    com_position_error_rms_m: float | None = None
    com_velocity_error_rms_mps: float | None = None
    trace: dict[str, list[float]] = field(default_factory=dict, repr=False)
    pushes: tuple[Push, ...] = field(default=(), repr=False)

    def to_json(self) -> dict[str, object]:
        """The result as plain JSON values (the trace and pushes left out)."""
        out = asdict(self)
        out.pop("trace")
        out.pop("pushes")
        return out


class TimedPlugin:
    """Wraps a plugin and keeps the wall time of each of its ticks [s]."""

    def __init__(self, plugin: Plugin) -> None:
        self.plugin = plugin
        self.name = plugin.name
        self.tick_s: list[float] = []

    def on_tick(self, tick: Tick) -> None:
        t0 = time.perf_counter()
        try:
            self.plugin.on_tick(tick)
        finally:
            self.tick_s.append(time.perf_counter() - t0)


class GroundContactWatch:
    """Plant-step hook: the first contact between the floor and any robot geom but the soles
    while the CoM is under ``max_com_height_m``, and the torso's linear speed then [m/s]."""

    def __init__(self, loop: ControlLoop, max_com_height_m: float) -> None:
        scene = loop.scene
        self.max_com_height_m = max_com_height_m
        self.base = scene.base_body_id
        self.model = scene.model
        self.floor = scene.floor_geom_id
        self.feet = set(scene.sole_geom_ids)
        self.torso = scene.torso_body_id
        self.time_s: float | None = None
        self.body: str | None = None
        self.torso_speed_mps: float | None = None
        self._velocity = np.zeros(6)

    def __call__(self, loop: ControlLoop) -> None:
        if self.time_s is not None:
            return
        data = loop.data
        n = data.ncon
        if n == 0 or data.subtree_com[self.base][2] > self.max_com_height_m:
            return
        geoms = data.contact.geom[:n]
        for a, b in geoms:
            other = b if a == self.floor else a if b == self.floor else -1
            if other >= 0 and other not in self.feet:
                self.time_s = float(data.time)
                body = int(self.model.geom_bodyid[other])
                self.body = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
                mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_BODY, self.torso, self._velocity, 0)
                self.torso_speed_mps = float(np.linalg.norm(self._velocity[3:]))
                return


class JointLimitWatch:
    """Plant-step hook: how far [rad] the robot's limited hinge joints have gone past their
    model ranges (MuJoCo's limits are soft), the largest over the run, and the joint."""

    def __init__(self, model: mujoco.MjModel) -> None:
        hinge = (model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) & (model.jnt_limited == 1)
        self.joints = np.flatnonzero(hinge)
        self.qpos = model.jnt_qposadr[self.joints]
        self.low, self.high = model.jnt_range[self.joints, 0], model.jnt_range[self.joints, 1]
        self.names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(j)) for j in self.joints]
        self.excess_rad = 0.0
        self.joint: str | None = None

    def __call__(self, loop: ControlLoop) -> None:
        q = loop.data.qpos[self.qpos]
        excess = np.maximum(q - self.high, self.low - q)
        k = int(np.argmax(excess))
        if excess[k] > self.excess_rad:
            self.excess_rad, self.joint = float(excess[k]), self.names[k]


def _percentile_us(values: list[float], q: float) -> float | None:
    return float(np.percentile(np.array(values) * 1e6, q)) if values else None


def run_scenario(
    scenario: Scenario,
    model: FallPredictor | str | Path | None = None,
    fallback: Fallback | str | None = None,
    plugins: tuple[Plugin, ...] = (),
    solver: str = "osqp",
    video: str | Path | None = None,
    video_fps: float = 30.0,
    monitor_kind: str = "thread",
    monitor_config: MonitorConfig | None = None,
    reflex: bool | None = None,
) -> ScenarioResult:
    """Run ``scenario`` with the fall monitor of ``model`` (a directory or a loaded model; None:
    no monitor) and ``fallback`` (a Fallback, the name of a shipped one, or None/"none");
    ``reflex``: the capture-point reflex
    (:class:`~safety_monitor.runtime.capture_point_reflex.CapturePointReflex`) beside the monitor
    as a second trigger of the fallback (None: beside a monitor, where the fallback asks for it,
    its ``capture_point_reflex``, as ``step`` does, unless ``plugins`` hold one already; True /
    False: with it or without; True needs a fallback);
    ``video``: an .mp4 path to render the run to (see :mod:`safety_monitor.scenarios.video`);
    ``monitor_kind``: ``thread`` (FallMonitor in the loop) or ``process`` (ProcessMonitor: a
    worker process; ``model`` must then be a directory)."""
    if monitor_kind not in ("thread", "process"):
        raise InvalidConfigError("monitor_kind must be thread or process", "monitor_kind")
    if monitor_kind == "process" and not isinstance(model, str | Path):
        raise InvalidConfigError("a process monitor loads its model from a directory: give its path", "model")
    if video is not None and Path(video).suffix.lower() != ".mp4":
        raise InvalidConfigError(f"video must be an .mp4 file, got {Path(video).name!r}", "video")
    if not (is_number(video_fps) and np.isfinite(video_fps) and video_fps > 0):
        raise InvalidConfigError(f"video_fps must be a positive finite number, got {video_fps!r}", "video_fps")
    if monitor_config is not None and not isinstance(monitor_config, MonitorConfig):
        raise InvalidConfigError(
            f"monitor_config must be a MonitorConfig, got {type(monitor_config).__name__}", "monitor_config"
        )
    spec = load_spec(scenario.robot)
    wall0 = time.perf_counter()
    if isinstance(fallback, str):
        fallback = make_fallback(fallback, spec)
    own_reflex = any(isinstance(p, CapturePointReflex) for p in plugins)
    if reflex and fallback is None:
        raise InvalidConfigError("the capture-point reflex is a fallback's trigger: give a fallback", "reflex")
    if reflex is None:
        # Beside the monitor only, and not over a reflex of the caller's (its margin and period win).
        asks = fallback is not None and bool(getattr(fallback, "capture_point_reflex", False))
        reflex = model is not None and asks and not own_reflex
    if reflex and not own_reflex:
        # The monitor's gate bounds for the reflex too (it took the defaults whatever the monitor's).
        gate = monitor_config.plausibility if monitor_config is not None else None
        plugins = (*plugins, CapturePointReflex(spec, plausibility=gate))
    if fallback is not None and model is None and not plugins:
        raise InvalidConfigError("a fallback needs a trigger: give a model or alarm-raising plugins", "fallback")
    # Another robot's model: a clear error now. A process monitor loads its own from the path.
    loaded = load_predictor(model, robot=spec.name) if isinstance(model, str | Path) else model
    if monitor_kind != "process":
        model = loaded
    # A fallback that does no harm on a false alarm (step) asks for an eager monitor: the model's
    # threshold at the false-alarm rate it accepts; a threshold or rate given by the caller wins.
    fpr, fixed = getattr(fallback, "alarm_fpr", None), getattr(fallback, "alarm_threshold", None)
    given = monitor_config or MonitorConfig()
    chosen = given.threshold is not None or given.alarm_fpr is not None
    if (fpr is not None or fixed is not None) and not chosen:
        eager = asked_threshold(fpr, fixed, loaded)
        if eager is not None:
            monitor_config = replace(given, threshold=eager)
    monitor: FallMonitor | ProcessMonitor | None = None
    if monitor_kind == "process":
        from safety_monitor.runtime.monitor_process import ProcessMonitor

        assert isinstance(model, str | Path)
        # A simulation: the verdict is waited for on its due tick, so that a seed gives one trajectory.
        monitor = ProcessMonitor(model, spec, monitor_config, simulation_lockstep=True)
    elif model is not None:
        assert isinstance(model, FallPredictor)
        monitor = FallMonitor(model, spec, monitor_config)
    try:
        return _run(scenario, spec, monitor, fallback, plugins, solver, video, video_fps, wall0)
    finally:
        if monitor is not None and not isinstance(monitor, FallMonitor):
            monitor.close()


def _run(
    scenario: Scenario,
    spec: RobotSpec,
    monitor: FallMonitor | ProcessMonitor | None,
    fallback: Fallback | None,
    plugins: tuple[Plugin, ...],
    solver: str,
    video: str | Path | None,
    video_fps: float,
    wall0: float,
) -> ScenarioResult:
    timed = TimedPlugin(monitor) if monitor is not None else None
    all_plugins = (*((timed,) if timed is not None else ()), *plugins)
    pushes = scenario.pushes(spec)
    duration = scenario.duration_s
    if duration is not None and not (finite_float(duration) is not None and duration > pushes[-1].end_s):
        # A run that ends before the push has no outcome ("recovered" from nothing); an infinite
        # one never returns when the robot stands.
        raise InvalidConfigError(
            f"duration_s must be finite and outlast the last push, which ends at {pushes[-1].end_s:.3f} s; "
            f"got {duration} s",
            "duration_s",
        )
    watch: list[GroundContactWatch] = []
    limits: list[JointLimitWatch] = []
    frames: list[tuple[float, np.ndarray]] = []
    frame_period_s = 1.0 / video_fps
    # (time, CoM x, y) of a run cut at duration_s: the last SETTLED_WINDOW_S and a little more.
    track: deque[tuple[float, float, float]] = deque()

    def on_plant_step(loop: ControlLoop) -> None:
        if duration is not None:
            com = loop.data.subtree_com[loop.scene.base_body_id]
            now = float(loop.data.time)
            track.append((now, float(com[0]), float(com[1])))
            while len(track) > 2 and now - track[1][0] >= SETTLED_WINDOW_S:
                track.popleft()
        if not watch:
            standing = float(loop.data.subtree_com[loop.scene.base_body_id][2])
            watch.append(GroundContactWatch(loop, IMPACT_HEIGHT_FRACTION * standing))
            limits.append(JointLimitWatch(loop.scene.model))
        watch[0](loop)
        limits[0](loop)
        if video is not None and loop.data.time + 1e-9 >= len(frames) * frame_period_s:
            frames.append((float(loop.data.time), loop.data.qpos.copy()))

    result, loop = simulate_push(
        spec,
        pushes,
        duration_s=scenario.duration_s,
        solver=solver,
        plugins=all_plugins,
        fallback=fallback,
        body=scenario.body,
        on_plant_step=on_plant_step,
        state=scenario.state,
        seed=scenario.seed,
    )
    contact = watch[0]
    errors: dict[str, float] = {}
    if isinstance(loop.state_source, EstimatedState):
        errors = loop.state_source.errors.summary()
    if video is not None:
        from safety_monitor.data.runner import body_id
        from safety_monitor.scenarios.video import write_video

        pushed = loop.scene.torso_body_id if scenario.body is None else body_id(loop.scene, scenario.body)
        write_video(loop.scene, frames, pushes, pushed, video, video_fps)
    alarm = monitor.alarm if monitor is not None else None
    trigger = loop.alarm  # what the loop acted on: the monitor's, or a user plugin's
    heights = loop.record.com_height_m
    fall = result.fall_time_s
    # The monitor's alarm where a monitor runs (a reflex that engaged while it stayed silent is
    # alarm_source and fallback_time_s, not the monitor's alarm); with none, the loop's.
    acted = trigger if monitor is None else None
    lead_start = alarm.time_s if alarm is not None else acted.time_s if acted is not None else None
    # Cut at duration_s, or run on past its settling time (the runner extends a run once), and
    # still sinking or moving: no outcome. A robot standing still but low is decided.
    undecided = (duration is not None or result.extended) and not result.fell and still_moving(loop)
    if duration is not None and not result.fell and not undecided:
        undecided = creeping(track)  # cut by the caller, not by the runner's rules: not settled yet
    standing = contact.time_s is None and heights[-1] >= STANDING_HEIGHT_FRACTION * heights[0]
    return ScenarioResult(
        robot=spec.name,
        fault=scenario.fault,
        force_n=scenario.force_n,
        direction_deg=scenario.direction_deg,
        body=scenario.body or spec.torso_link,
        seed=scenario.seed,
        fell=result.fell,
        recovered=not result.fell and not undecided and standing,
        fault_time_s=pushes[0].start_s,
        fault_end_s=pushes[-1].end_s,
        fall_time_s=fall,
        alarm_time_s=lead_start,
        alarm_probability=alarm.probability if alarm is not None else None,
        alarm_threshold=monitor.threshold if monitor is not None else None,
        predicted_lead_time_s=alarm.predicted_lead_time_s if alarm is not None else None,
        predicted_interval=alarm.interval if alarm is not None else None,
        true_lead_time_s=fall - lead_start if fall is not None and lead_start is not None else None,
        response_time_s=lead_start - pushes[0].start_s if lead_start is not None else None,
        alarm_source=trigger.source if trigger is not None else None,
        alarm_reason=alarm.reason if alarm is not None else acted.reason if acted is not None else None,
        fallback=fallback.name if fallback is not None else "none",
        fallback_triggered=loop.fallback_engaged_time_s is not None,
        fallback_time_s=loop.fallback_engaged_time_s,
        ground_contact_time_s=contact.time_s,
        ground_contact_body=contact.body,
        impact_torso_speed_mps=contact.torso_speed_mps,
        joint_limit_excess_rad=limits[0].excess_rad,
        joint_limit_excess_joint=limits[0].joint,
        min_com_height_m=float(min(heights)),
        final_com_height_m=float(heights[-1]),
        controller_tick_us_p50=result.controller_tick_us_p50,
        controller_tick_us_p99=result.controller_tick_us_p99,
        monitor_update_us_p50=_percentile_us(timed.tick_s, 50) if timed is not None else None,
        monitor_update_us_p99=_percentile_us(timed.tick_s, 99) if timed is not None else None,
        monitor_status=monitor.status.value if monitor is not None else None,
        monitor_degraded=dict(monitor.degraded) if monitor is not None else {},
        solver_failures=result.solver_failures,
        plugin_errors=result.plugin_errors,
        simulated_s=result.simulated_s,
        wall_s=time.perf_counter() - wall0,
        state=scenario.state,
        fallback_errors=loop.counters.fallback_errors,
        fallback_error=loop.counters.errors.get(f"fallback {fallback.name}") if fallback is not None else None,
        fallback_ticks=sum(source.startswith("fallback") for source in loop.record.command_source),
        undecided=undecided,
        base_orientation_error_rms_rad=errors.get("base_orientation_rad_rms"),
        base_velocity_error_rms_mps=errors.get("base_velocity_mps_rms"),
        com_position_error_rms_m=errors.get("com_position_m_rms"),
        com_velocity_error_rms_mps=errors.get("com_velocity_mps_rms"),
        trace={
            "time_s": list(loop.record.time_s),
            "com_height_m": list(heights),
            "fallback_active": [float(s.startswith("fallback")) for s in loop.record.command_source],
        },
        pushes=pushes,
    )

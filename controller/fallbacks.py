"""Fallback behaviours that take over the command once the fall monitor alarms.

Two ship with the library; users register their own (anything with ``name``, ``engage`` and
``command``, see :class:`controller.plugins.Fallback`):

- :class:`RecoverFallback` (``recover``): a second standing QP tuned for push recovery. It lets the
  desired centroidal moment pivot leave the support polygon (the hip strategy: the QP finds the
  missing moment in the upper body's angular momentum because the torso and posture tasks are
  all but released) and raises the capture-point gain. An optional squat lowers the CoM (omega =
  sqrt(g / z) grows as z drops); it is off by default because on Talos it measured worse.
- :class:`CrouchFallback` (``crouch``): protective. Gravity compensation plus a soft joint PD
  whose reference sinks into a deep crouch, with heavy joint damping: when the fall cannot be
  stopped the robot meets the ground lower and slower.

Both are deterministic and keep no state beyond the engagement time; a failed QP gives gravity
compensation plus damping for that tick (counted in ``failures``), and a fallen robot's failure
streak backs off as in the loop (:class:`controller.backoff.FailureBackoff`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np

from controller.backoff import FailureBackoff
from controller.config_checks import check_field_types, check_non_negative
from controller.gains import StandingGains, gains_for
from controller.guarded_qp import FAILURE_BACKOFF_TICKS, GuardedQP
from controller.plugins import Alarm, Tick
from controller.posture_pd import PosturePD
from controller.sole_release import SoleRelease
from controller.stance_reference import standing_reference_at
from controller.standing_qp import StandingQP
from robots.errors import InvalidConfigError
from robots.pinocchio_model import build_pinocchio_model, standing_configuration
from robots.spec import RobotSpec

if TYPE_CHECKING:
    from controller.step_fallback import StepConfig, StepFallback


def _smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass(frozen=True)
class RecoverConfig:
    """Recovery QP settings. squat_m: CoM lowered by [m] over squat_s [s]; the rest overrides
    the robot's standing gains (see :class:`controller.gains.StandingGains`)."""

    squat_m: float = 0.0
    squat_s: float = 0.4
    dcm_gain: float = 5.0
    cmp_margin_m: float = 0.4
    torso_weight: float = 0.001
    torso_kp: float = 5.0
    torso_kd: float = 10.0
    posture_weight: float = 1e-5  # the joints free for the hip and arm strategy (1e-3 standing)

    def __post_init__(self) -> None:
        check_field_types(self)
        check_non_negative(self, ("squat_m", "cmp_margin_m", "torso_weight", "torso_kp", "torso_kd", "posture_weight"))
        if not self.dcm_gain > 0:
            raise InvalidConfigError("dcm_gain must be positive", "dcm_gain")
        if not self.squat_s > 0:
            raise InvalidConfigError("squat_s must be positive", "squat_s")

    def gains(self, base: StandingGains) -> StandingGains:
        return replace(
            base,
            dcm_gain=self.dcm_gain,
            cmp_margin_m=self.cmp_margin_m,
            torso_weight=self.torso_weight,
            torso_kp=self.torso_kp,
            torso_kd=self.torso_kd,
            posture_weight=self.posture_weight,
        )


# The CoM height a recover's squat must leave over the soles [m].
MIN_SQUAT_HEIGHT_M = 0.2


class RecoverFallback:
    """Push recovery: hip strategy + squat under a second standing QP (see the module doc).

    The QP is the standing formulation (:class:`~controller.standing_qp.StandingQP`: the same
    task and contact objects) with :class:`RecoverConfig`'s weights and gains.
    """

    name = "recover"

    def __init__(self, spec: RobotSpec, config: RecoverConfig | None = None, solver: str = "osqp") -> None:
        self.spec = spec  # the robot it is built for (ControlLoop refuses another's)
        self.config = config or RecoverConfig()
        self.controller = StandingQP(spec, self.config.gains(gains_for(spec.name)), solver=solver)
        model = self.controller.model
        self._q_ref = standing_configuration(spec, model)
        self._sole_frames = [model.getFrameId(sole.frame) for sole in spec.soles]
        self.guard = GuardedQP(self.controller, FAILURE_BACKOFF_TICKS)
        self.guard.reset(self._q_ref)
        self.controller.reset(self._q_ref)
        self._height_ref_m = float(self.controller.com_ref[2])
        if self.config.squat_m > self._height_ref_m - MIN_SQUAT_HEIGHT_M:
            # squat_m 2.0 drove Talos's CoM reference to -1.1 m, into the floor.
            raise InvalidConfigError(
                f"squat_m {self.config.squat_m} m leaves under {MIN_SQUAT_HEIGHT_M} m of the standing CoM height "
                f"{self._height_ref_m:.3f} m",
                "squat_m",
            )
        self.engaged_s: float | None = None
        # Its QP holds both soles as the standing one does: a sole the robot lifts is released
        # the same way (controller.sole_release).
        self.sole_release = SoleRelease(self.controller)

    @property
    def backoff(self) -> FailureBackoff:
        return self.guard.backoff

    @property
    def failures(self) -> int:
        return self.guard.failures

    def engage(self, tick: Tick, alarm: Alarm) -> None:
        require_finite(tick, self.name)
        # The standing posture where the robot stands (not at the origin), both soles in contact
        # again, the support box from the soles as they are.
        controller = self.controller
        q_ref = standing_reference_at(controller.model, controller.data, self._q_ref, tick.q, self._sole_frames)
        controller.reset(q_ref)
        controller.set_support(tick.q)
        self.sole_release.reset()
        # A sole the loop's QP had released, still up: released at once, not planned on for
        # release_s first.
        self.sole_release.release_lifted(tick)
        self._height_ref_m = float(self.controller.com_ref[2])
        self.guard.reset(q_ref)
        self.engaged_s = tick.time_s

    def command(self, tick: Tick) -> np.ndarray:
        require_finite(tick, self.name)
        start = tick.time_s if self.engaged_s is None else self.engaged_s
        self.sole_release.follow(tick)  # its own QP, which commands now
        c = self.config
        self.controller.com_ref[2] = self._height_ref_m - c.squat_m * _smoothstep((tick.time_s - start) / c.squat_s)
        return self.guard.command(tick.q, tick.v)


@dataclass(frozen=True)
class CrouchConfig:
    """Protective crouch: the knee bends by ``depth_rad`` (hip and ankle by half, so the soles
    stay flat) over ``crouch_s`` [s], under joint stiffness ``kp`` [N m/rad] and damping ``kd``
    [N m s/rad] on top of gravity compensation."""

    depth_rad: float = 1.0
    crouch_s: float = 0.3
    kp: float = 300.0
    kd: float = 60.0

    def __post_init__(self) -> None:
        check_field_types(self)
        check_non_negative(self, ("depth_rad", "kp", "kd"))
        if not self.crouch_s > 0:
            raise InvalidConfigError("crouch_s must be positive", "crouch_s")


def crouch_offsets(spec: RobotSpec, model_q_index: dict[str, int], q_stand: np.ndarray, depth_rad: float) -> np.ndarray:
    """Configuration offsets (nq,) of a crouch: knees flex by ``depth_rad`` in the sense they
    already flex standing; hips and ankles by half of it, the other way, so the shank and thigh
    turn together and the soles stay flat."""
    offsets = np.zeros_like(q_stand)
    for leg in spec.legs:
        knee = model_q_index[leg.knee_pitch]
        sense = 1.0 if q_stand[knee] >= 0 else -1.0
        offsets[knee] = sense * depth_rad
        offsets[model_q_index[leg.hip_pitch]] = -0.5 * sense * depth_rad
        offsets[model_q_index[leg.ankle_pitch]] = -0.5 * sense * depth_rad
    return offsets


class CrouchFallback:
    """Protective fallback: sink into a damped crouch (see the module doc)."""

    name = "crouch"

    def __init__(self, spec: RobotSpec, config: CrouchConfig | None = None) -> None:
        self.spec = spec  # the robot it is built for (ControlLoop refuses another's)
        self.config = config or CrouchConfig()
        model = build_pinocchio_model(spec)
        self.model = model
        q_stand = standing_configuration(spec, model)
        index = {model.names[j]: model.joints[j].idx_q for j in range(2, model.njoints)}
        self._offsets = crouch_offsets(spec, index, q_stand, self.config.depth_rad)
        # The PD's targets kept in the joints' ranges (a deep crouch from bent knees went past them).
        self._lower, self._upper = model.lowerPositionLimit[7:].copy(), model.upperPositionLimit[7:].copy()
        self._pd = PosturePD(model, q_stand, self.config.kp, self.config.kd)
        self._start_q = q_stand[7:].copy()
        self.engaged_s: float | None = None
        self.failures = 0

    def engage(self, tick: Tick, alarm: Alarm) -> None:
        require_finite(tick, self.name)
        self.engaged_s = tick.time_s
        self._start_q = np.array(tick.q[7:], dtype=float)

    def command(self, tick: Tick) -> np.ndarray:
        start = tick.time_s if self.engaged_s is None else self.engaged_s
        s = _smoothstep((tick.time_s - start) / self.config.crouch_s)
        self._pd.q_ref = np.clip(self._start_q + s * self._offsets[7:], self._lower, self._upper)
        return self._pd.torques(tick.q, tick.v)


def require_finite(tick: Tick, fallback: str) -> None:
    """Refuse a tick whose q or v is not finite: a fallback that engaged on it, or planned from it,
    would keep the garbage (the loop sends its safe command for that tick and asks again)."""
    if not tick.finite():
        raise ValueError(f"the {fallback} fallback was given a state with NaN or infinite q or v")


FALLBACKS = ("recover", "crouch", "step")


def make_fallback(name: str, spec: RobotSpec) -> RecoverFallback | CrouchFallback | StepFallback | None:
    """A shipped fallback by name (``recover``, ``crouch``, ``step``), or None for ``none``."""
    if not isinstance(spec, RobotSpec):
        raise InvalidConfigError(f"spec must be a RobotSpec (robots.load_spec), got {type(spec).__name__}", "spec")
    if name == "none":
        return None
    if name == "recover":
        return RecoverFallback(spec)
    if name == "crouch":
        return CrouchFallback(spec)
    if name == "step":
        from controller.step_fallback import StepFallback

        return StepFallback(spec)
    raise InvalidConfigError(f"unknown fallback {name!r}; use one of none, {', '.join(FALLBACKS)}", "fallback")


def _shipped_step_config(name: str, spec: RobotSpec) -> StepConfig | None:
    """The config the shipped fallback ``name`` is built with on ``spec`` if it is ``step``, else None."""
    if name != "step":
        return None
    from controller.step_fallback import STEP_CONFIGS, StepConfig

    return STEP_CONFIGS.get(spec.name, StepConfig())


class ThresholdsByRate(Protocol):
    """A model that answers a false-alarm rate with its threshold
    (:meth:`safety_monitor.runtime.predictor.FallPredictor.threshold_at_fpr`)."""

    def threshold_at_fpr(self, fpr: float) -> float | None: ...


def asked_threshold(
    alarm_fpr: float | None, alarm_threshold: float | None, model: ThresholdsByRate | None
) -> float | None:
    """The monitor threshold a fallback asks for: ``model``'s threshold at the false-alarm rate
    ``alarm_fpr`` where the model carries a curve, else the fixed ``alarm_threshold`` (a model
    trained before curves, or none given); None: the model's own (calibrated) threshold."""
    if alarm_fpr is not None and model is not None:
        threshold = model.threshold_at_fpr(alarm_fpr)
        if threshold is not None:
            return threshold
    return alarm_threshold


def fallback_asks_threshold(name: str, spec: RobotSpec) -> bool:
    """Whether the shipped fallback ``name`` asks on ``spec`` for a threshold of its own (a rate
    or a fixed one; a rate asked of a model without a curve, with no fixed one, resolves to the
    model's own threshold)."""
    config = _shipped_step_config(name, spec)
    return config is not None and (config.alarm_fpr is not None or config.alarm_threshold is not None)


def fallback_alarm_threshold(name: str, spec: RobotSpec, model: ThresholdsByRate | None = None) -> float | None:
    """The monitor threshold the shipped fallback ``name`` asks for on ``spec`` with ``model``
    (None: the model's own), without building it (:func:`asked_threshold`)."""
    config = _shipped_step_config(name, spec)
    return None if config is None else asked_threshold(config.alarm_fpr, config.alarm_threshold, model)


def fallback_wants_reflex(name: str, spec: RobotSpec) -> bool:
    """Whether the shipped fallback ``name`` asks on ``spec`` to be engaged by the capture-point
    reflex too (``step``: :attr:`controller.step_fallback.StepConfig.capture_point_reflex`),
    without building it."""
    config = _shipped_step_config(name, spec)
    return config is not None and config.capture_point_reflex

"""The ``step`` fallback: take a step toward the capture point when the monitor predicts a fall.

On the alarm it plans a step (:mod:`controller.step_plan`: the swing foot and its landing point
from the capture point), removes the swing sole's contact from the whole-body QP, adds a
swing-foot task (:class:`controller.tasks.frame_task.FrameTask`) that follows a minimum-jerk
path with clearance (:mod:`controller.swing_trajectory`) and gives the CoM task the stance sole
alone as its support; the swing aims just under the support's ground (the floor under the
stance sole when the swing sole starts off the floor). Touchdown
is the swing sole's measured normal force over a fraction of the robot's weight (past the
swing's first half), or its lowest corner within 4 mm of the stance sole's at the swing's end,
or the swing's end plus a grace time if the sole is then within 1 cm of the floor (one grace
more at most otherwise): the contact is put back where the sole landed, the swing task removed,
and the robot stands on the new support polygon. When the capture point is still outside it
after ``settle_s``, the other foot steps (up to ``max_steps``). A sole that is lifted and
unloaded when the fallback engages steps at once.

Everything runs on one :class:`~controller.standing_qp.StandingQP`, whose contacts and tasks are
switched by name; the solver's workspace (DAQP's, the default) is set up once per contact set
and kept, never per tick.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from controller.config_checks import check_field_types, check_non_negative
from controller.contacts import SoleContact
from controller.fallbacks import CrouchFallback, require_finite
from controller.gains import gains_for
from controller.guarded_qp import GuardedQP
from controller.plugins import Alarm, Tick
from controller.stance_reference import standing_reference_at
from controller.standing_qp import StandingQP
from controller.step_plan import Foot, StepLimits, StepPlan, plan_for, plan_step
from controller.swing_trajectory import SwingTrajectory
from controller.tasks.frame_task import FrameTask
from models.capture_point import GRAVITY_MPS2
from models.linalg import heading_rad
from models.support_polygon import signed_distance_to_edges
from robots.errors import InvalidConfigError
from robots.pinocchio_model import robot_mass_kg, standing_configuration
from robots.spec import RobotSpec

# Reach per robot [m]: Talos's soles stand 0.17 m apart (0.13 m wide), G1's 0.24 m (0.06 m wide).
# G1, monitor trigger, 26 abrupt would-fall pushes up to 2x (study, --count 30): forward / back /
# out 0.30 / 0.22 / 0.45 saved 14, 0.40 / 0.30 / 0.45 17, 0.45 / 0.35 / 0.50 21, 0.50 / 0.40 /
# 0.55 20, 0.55 / 0.45 / 0.60 19; out 0.40 14, 0.47 18, 0.53 22 (docs/experiments.md, 2026-12-20).
STEP_LIMITS = {
    "talos": StepLimits(max_forward_m=0.45, max_backward_m=0.35, min_width_m=0.17, max_width_m=0.60),
    "g1": StepLimits(max_forward_m=0.45, max_backward_m=0.35, min_width_m=0.20, max_width_m=0.50),
}
# The monitor threshold the step asks for on a model without a false-alarm curve (see
# STEP_ALARM_FPR for one with a curve): a false alarm costs a step, not a fall (stepping at
# the onset of 24 safe Talos pushes, 0.3-0.9x the threshold from every 45 deg, floored none; of
# 61 in a larger study, none since the soles' yaw torque is bounded, one incipient push before;
# but see the knife edge in docs/experiments.md), and an alarm at 0.3 comes 0.40 s after the onset
# (median, Talos omni test set) against 0.96 s at the calibrated FPR-0 threshold: the step needs
# the time. 23 % of safe test pushes then step.
# A swing sole whose lowest corner is this close over the stance sole's has landed [m]; one still
# higher at the touchdown grace's end is in the air [m].
LANDED_CLEARANCE_M = 0.004
GRACE_CLEARANCE_M = 0.01
# A sole unloaded and this high over the other on engagement is lifted: it steps at once [m] (the
# standing QP's sole release lifts at 5 mm too).
LIFTED_CLEARANCE_M = 0.005
# The longest swing a StepConfig takes [s]: a step is a fraction of a second (Talos 0.2, G1 0.17).
MAX_SWING_S = 2.0
# ... and the shortest [s]: 25 ticks at 500 Hz. A swing of 0.1 ms jumped the sole's reference the
# whole step on the first tick after lift-off, and touchdown (armed half a swing in) was taken on
# that tick with the sole still loaded: a "step" whose foot never moved.
MIN_SWING_S = 0.05
STEP_ALARM_THRESHOLD = 0.3
# A probability is a point on one model's scale, so G1 asks for its own: its model (omni-cp, 2900
# episodes) alarms at 0.9 on 11 % of g1-omni-test's safe pushes with 0.98 s of mean lead, where
# the omni model on the same episodes did at 0.3; at 0.3 it alarms on 39 % (1.22 s). Beside the capture-point
# reflex both saved the same 49 of 58 would-fall pushes of the count-30 study, run for run, with
# 16 safe pushes stepped on at 0.9 against 33 (docs/experiments.md, 2026-12-21, eighth session).
G1_STEP_ALARM_THRESHOLD = 0.9
# A probability is a point on one model's scale, a false-alarm rate is not: what step asks each
# model for is the threshold at which this share of its validation set's safe trajectories alarms
# (whole trajectories). Each robot keeps the level its fixed threshold had on its model: Talos's
# 0.3 alarmed on 46 of 160 (0.29) validation safe trajectories (0.31 of talos-omni-test's safe
# pushes); G1's 0.9 on 36 of 260 (0.14) of the 2900-episode model's, 0.11 of g1-omni-test's, and
# G1 asks for 0.12: on the 5000-episode model 0.12 is 0.59, where its step studies (0.6) saved
# what the 2900-episode one did at 0.9, run counts the same (docs/experiments.md, 2026-12-22).
STEP_ALARM_FPR = 0.29
G1_STEP_ALARM_FPR = 0.12


@dataclass(frozen=True)
class StepConfig:
    """Stepping settings.

    swing_s: swing duration [s] (0.2: the capture point grows by e^(omega T) while one sole stands,
    1.95x against 2.72x at 0.3 s on Talos; with the onset trigger 28 of 28 abrupt would-fall pushes
    up to 2x stood against 24 at 0.3 s, G1 24 of 26 against 20, and on G1 no safe incipient push
    floored against 17 of 30 at 0.3 s); clearance_m: swing-foot height at mid-swing [m];
    swing_horizontal_fraction: the sole's horizontal motion ends at this fraction of the swing
    (:class:`controller.swing_trajectory.SwingTrajectory`), so that a touchdown that comes early
    still comes with no horizontal speed. 1 by default: on G1 (monitor trigger, 26 abrupt would-fall
    pushes up to 2x) 1.0 caught 21 with 0.100 rad at most past a joint range (one ankle roll, the
    sole landing 0.04 s early while sweeping outward), 0.9 caught 17 with 0.062, 0.8 caught 19 with
    0.025 (with ``cmp_margin_m`` 0.3, on 56 abrupt runs: 44 against 37 at 0.8): the earlier end
    costs more steps than it saves the ankles; swing_weight, swing_kp, swing_kd: the swing-foot
    task's weight and PD [1/s^2], [1/s]; touchdown_fraction: touchdown when the swing sole carries
    this fraction of the weight, and a sole under it is unloaded (under 0.5: at half, both soles
    of a balanced stance are unloaded); touchdown_grace_s: touchdown at the latest this long after
    the swing's end, the sole within 1 cm of the floor (two graces if it is higher) [s];
    settle_s: double support before judging whether another step is needed [s];
    max_steps: steps per engagement; dcm_gain: the CoM task's capture-point gain while stepping;
    wait_s: on engagement, the longest wait in double support for the capture point to leave the
    support polygon, or to move ``wait_motion_m`` [m] from where it was (an alarm raised during a
    push comes before the push has shown its direction) [s]; a capture point that neither left nor
    moved by then needs no step (standing again: a push that moves it out later still steps);
    replan_fraction: the landing point follows the predicted capture point over this first fraction
    of the swing, then stays; overshoot_m: the landing point's lead on the predicted capture point
    along its motion [m]; alarm_fpr: the false-alarm rate the fallback accepts (a share of survived
    pushes it engages on): it asks the monitor for the model's threshold at that rate, from the
    curve a trained model carries (:meth:`safety_monitor.runtime.predictor.FallPredictor.threshold_at_fpr`);
    alarm_threshold: the probability asked for where the model has no curve (trained before
    the library made them), or where ``alarm_fpr`` is None (both None: the model's calibrated
    threshold); capture_point_reflex: whether it asks to be engaged also by the
    capture-point reflex (:class:`safety_monitor.runtime.capture_point_reflex.CapturePointReflex`:
    the capture point out of the loaded soles' polygon, looked at every control tick), whichever of
    it and the monitor alarms first. On by default: the monitor's 40 Hz windows need 46-200 ms after
    an abrupt push's onset, in which G1's capture point doubles its distance; abrupt would-fall
    pushes up to 2x (study, every azimuth) recovered G1 49 against 45 of 58 (seed 1), 53 against 49
    (count 60), 101 against 95 of 115 (count 120), Talos 58 of 58 either way; the step engaged on
    1.2-1.55x as many safe pushes and floored none (README, Fallbacks); capture_margin_m: after a step,
    the capture point must be this far inside the support box [m], and the trailing foot loaded, or
    the trailing foot steps too; torsion_limit: each sole's yaw torque bounded by what friction over
    it holds (:class:`controller.gains.StandingGains`): without it the QP asked a single stance sole
    for more yaw torque than it holds, and the sole spun on the ground (seen: 140 deg within 0.4 s
    of a lateral step, the robot turning with it); contact_wrench_cone: each sole's rows the contact
    wrench cone of its rectangle (:class:`controller.contacts.SoleContact`), so that the QP asks a
    stance sole only for wrenches forces at its corners can make (the separate rows let it ask for
    the CoP at a corner with a yaw torque the tangential force cannot give). Abrupt would-fall
    pushes up to 2x, every azimuth (study, 2026-12-25): G1 56 against 53 of 58 with step's trigger
    (count 60), 51 against 49 (seed 1), 48 against 47 with the monitor alone, 55 against 53 at the
    onset; Talos 58 of 58 either way; no safe push floored; cmp_margin_m: how far past the support
    box the CoM task's desired ZMP may go [m] (:class:`controller.tasks.ComTask`): the contacts
    cannot put the ZMP there, and the QP's compromise turns the upper body, whose angular momentum
    puts the centroidal moment pivot past the sole (the hip strategy, on one foot). Abrupt
    would-fall pushes up to 2x, every azimuth (study, --count 60), recovered with 0 against 0.3: G1 38 against 46 of
    58 on the monitor's trigger, 41 against 49 at the onset; Talos (its ZMP on the polygon before)
    55 against 58, 57 against 58. On G1's 56 monitor-trigger runs 0.05 caught 34, 0.15 39, 0.2 42,
    0.3 44, 0.4 and 0.6 43, and freeing the upper body further (torso weight 0.001, posture 1e-5, as
    ``recover``) 30; polygon_zmp: the desired ZMP on the support polygon rather than its bounding
    box (:class:`controller.gains.StandingGains`; the margin then does not apply); capture_polygon:
    whether the capture point is in the support (to step or not, after a step and while standing) is
    judged on the support polygon, the active soles' hull, rather than its bounding box, whose
    corner lies off both soles once they are staggered: the capture point held there while the robot
    slowly fell (G1, abrupt pushes up to 2x, study: 47 against 46 of 58 with the monitor, 50 against
    49 at the onset, seed 1 37 against 35, count 120 89 against 87 and 97 against 95 of 115; count
    30's incipient pushes 23 against 18 and 24 against 22; Talos's abrupt unchanged at 58 of 58, its
    count-30 incipient at the onset 27 against 23 of 31; no safe push floored); joint_limits,
    joint_limit_braking_radps2: each joint's acceleration bounded so that braking at this
    deceleration [rad/s^2] still stops it inside its range (soft bounds,
    :class:`controller.tasks.JointPositionLimits`; without them the joints went up to 0.085 rad past
    their ranges in steps that caught a fall, MuJoCo's limits being soft. Talos, engaged at the
    onset of 28 abrupt would-fall pushes: 100 rad/s^2 caught 28 with 0.002 rad at most past a range,
    50 caught 27 with 0.004, 20 caught 27 with 0.014: braking from further out cost a strong lateral
    push its step's reach); crouch_tilt_deg: the second stage, off by default (None): the base
    tilted this far from upright [deg] means the steps have not caught the fall, and the protective
    crouch (:class:`controller.fallbacks.CrouchFallback`) takes over to the end. Measured at 45 deg
    (no run the steps saved tilted past 39 deg on Talos, 34 on G1): it took over in all 29 falls the
    steps left (eager monitor, both robots, abrupt and incipient) and in no run they saved, but too
    late to matter: impact torso speed 3.25 against 3.17 m/s mean, 4.16 against 4.68 max
    (docs/experiments.md, "A second stage"); prompt_step_s: after a touchdown, the other foot steps
    as soon as this long [s] has passed with the capture point outside the support polygon, instead
    of after ``settle_s`` (None: always ``settle_s``). In double support the ZMP can go no further
    than the outer sole's edge, so a capture point outside it diverges by e^(omega t) while the
    robot settles: in the pendulum a side-shuffle (the trailing foot in, the outer one out again,
    the legs never crossing) holds a capture point at most 1.1 cm past the landed sole with G1's
    0.15 s settle and 4.4 cm with none (``benchmarks/step_capture_region.py``). Off by default: at
    0.03 s (the landing's impact passed) G1's abrupt pushes up to 2x (study) stood 51, 45 and 97
    times with the monitor against 51, 43 and 99 (count 60, seed 1, count 120) and 54, 51 and 105 at
    the onset against 52, 50 and 102, count 30's with the incipient pushes 48 against 48 and 45
    against 47, Talos's count 60 57 against 58 with the monitor, no safe push floored: within one
    run's chaos on the monitor's trigger (docs/experiments.md, "The settle after a touchdown").
    """

    swing_s: float = 0.2
    clearance_m: float = 0.05
    swing_horizontal_fraction: float = 1.0
    swing_weight: float = 10.0
    swing_kp: float = 400.0
    swing_kd: float = 40.0
    touchdown_fraction: float = 0.1
    touchdown_grace_s: float = 0.2
    settle_s: float = 0.15
    max_steps: int = 4
    dcm_gain: float = 3.0
    wait_s: float = 0.3
    wait_motion_m: float = 0.05
    capture_margin_m: float = 0.03
    replan_fraction: float = 0.6
    overshoot_m: float = 0.06
    alarm_fpr: float | None = STEP_ALARM_FPR
    alarm_threshold: float | None = STEP_ALARM_THRESHOLD
    capture_point_reflex: bool = True
    torsion_limit: bool = True
    contact_wrench_cone: bool = True
    polygon_zmp: bool = False
    capture_polygon: bool = True
    joint_limits: bool = True
    joint_limit_braking_radps2: float = 100.0
    crouch_tilt_deg: float | None = None
    cmp_margin_m: float = 0.3
    prompt_step_s: float | None = None

    def __post_init__(self) -> None:
        check_field_types(self)  # NaN, infinities, strings and booleans for numbers: refused by name
        check_non_negative(
            self,
            (
                "clearance_m",
                "swing_kp",
                "swing_kd",
                "touchdown_grace_s",
                "settle_s",
                "wait_s",
                "wait_motion_m",
                "overshoot_m",
                "joint_limit_braking_radps2",
                "capture_margin_m",
            ),
        )
        for name in ("swing_s", "swing_weight", "touchdown_fraction", "dcm_gain"):
            if not getattr(self, name) > 0:
                raise InvalidConfigError(f"{name} must be positive", name)
        if self.swing_s > MAX_SWING_S:  # 300 s overflowed the planner's exp(omega T) on every tick
            raise InvalidConfigError(f"swing_s must be at most {MAX_SWING_S} s, got {self.swing_s}", "swing_s")
        if self.swing_s < MIN_SWING_S:
            raise InvalidConfigError(f"swing_s must be at least {MIN_SWING_S} s, got {self.swing_s}", "swing_s")
        # The same fraction says "touched down" for the swing sole and "unloaded" for the other:
        # at half the weight or more both soles of a balanced double support are unloaded, and
        # the robot stepped after every landing until max_steps.
        if not 0 < self.touchdown_fraction < 0.5:
            raise InvalidConfigError("touchdown_fraction must be in (0, 0.5)", "touchdown_fraction")
        if not 0 < self.replan_fraction <= 1:
            raise InvalidConfigError("replan_fraction must be in (0, 1]", "replan_fraction")
        if not 0 < self.swing_horizontal_fraction <= 1:
            raise InvalidConfigError("swing_horizontal_fraction must be in (0, 1]", "swing_horizontal_fraction")
        if self.replan_fraction > self.swing_horizontal_fraction:
            # A landing replanned after the sole's horizontal motion has ended jumps its reference
            # with no velocity to follow it (0.14 m in one tick).
            raise InvalidConfigError(
                "replan_fraction must not exceed swing_horizontal_fraction (no replan once the sole stops moving "
                "sideways)",
                "replan_fraction",
            )
        if not self.cmp_margin_m >= 0:
            raise InvalidConfigError("cmp_margin_m must be non-negative", "cmp_margin_m")
        if self.max_steps < 1:
            raise InvalidConfigError("max_steps must be at least 1", "max_steps")
        if self.prompt_step_s is not None and not 0 <= self.prompt_step_s <= self.settle_s:
            raise InvalidConfigError("prompt_step_s must be in [0, settle_s] s, or None", "prompt_step_s")
        if self.alarm_fpr is not None and not 0 < self.alarm_fpr < 1:
            raise InvalidConfigError("alarm_fpr must be in (0, 1), or None", "alarm_fpr")
        if self.alarm_threshold is not None and not 0 < self.alarm_threshold < 1:
            raise InvalidConfigError("alarm_threshold must be in (0, 1), or None", "alarm_threshold")
        if self.crouch_tilt_deg is not None and not 0 < self.crouch_tilt_deg < 90:
            raise InvalidConfigError("crouch_tilt_deg must be in (0, 90) deg, or None", "crouch_tilt_deg")


class Phase(enum.Enum):
    STANDING = "standing"  # double support, not stepping
    WAITING = "waiting"  # engaged, double support until the capture point leaves the support
    SWING = "swing"
    LANDED = "landed"  # double support after a step
    CROUCH = "crouch"  # the fall is lost: the protective crouch commands to the end


# Per robot. G1 (33 kg, 0.06 m wide soles) steps with a softer, lower, quicker swing (engaged at the
# onset of 16 safe pushes from every 45 deg: 9 stood with kp 200 and 3 cm clearance, 3 with the
# Talos settings). With the 0.2 s swing planned in the base's heading, stepping at the onset of
# 64 safe G1 pushes (abrupt and incipient, every azimuth) floored none, and on the eager alarm
# none of the 11 it engaged on (study, --count 30), so G1 asks for an eager threshold too, its own (the 0.3 s swing had
# floored 17 of 30 safe incipient pushes at the onset). Its lighter limbs brake their joints at
# 200 rad/s^2 (monitor trigger, 26 abrupt would-fall pushes: 22 caught against 19 at Talos's
# 100, 22 at 400, 21 without the joint-limit rows). It swings in 0.17 s: with the capture test on
# the soles' hull, abrupt pushes up to 2x (study), 51 against 47 of 58 with the monitor and 52
# against 50 at the onset, seed 1 43 against 37 and 50 against 43, count 120 99 against 89 and
# 102 against 97 of 115, count 30 with the incipient pushes 48 against 47 and 47 against 48; no
# safe push floored (with the box test, 0.17 s had saved 45 against 44 of 56).
STEP_CONFIGS = {
    "talos": StepConfig(),
    "g1": StepConfig(
        swing_s=0.17,
        clearance_m=0.03,
        swing_kp=200.0,
        swing_kd=28.0,
        joint_limit_braking_radps2=200.0,
        alarm_fpr=G1_STEP_ALARM_FPR,
        alarm_threshold=G1_STEP_ALARM_THRESHOLD,
    ),
}


class StepFallback:
    """Stepping recovery (see the module doc). ``alarm_fpr`` and ``alarm_threshold``: the
    false-alarm rate and the fixed threshold that give the monitor threshold this fallback asks for
    (``config``'s; :func:`controller.fallbacks.asked_threshold`); ``capture_point_reflex``:
    whether it asks for the capture-point reflex as a second trigger (``config``'s). ``solver``: the QP backend
    (:func:`controller.qp_solvers.make_backend`); DAQP by default: with the joint-limit rows OSQP
    ran out of iterations on 1 % of a lateral step's ticks (each a tick of gravity compensation
    mid-swing), which DAQP, an active-set method exact on its active set, never did; its
    single-support tick p50 / p99 513 / 971 against OSQP's 555 / 1030 us
    (``benchmarks/step_tick.py``). With the contact wrench cone's rows (``StepConfig``'s, on) OSQP
    fails more: G1 engaged at the onset of a 1.5x push at 90 deg, 130 solves at OSQP's iteration
    limit against 3 without the cone, and the robot fell (DAQP: none, and it stood); the cone's
    studies ran on DAQP. With OSQP, turn the cone off."""

    name = "step"

    def __init__(self, spec: RobotSpec, config: StepConfig | None = None, solver: str = "daqp") -> None:
        if spec.name not in STEP_LIMITS:
            raise InvalidConfigError(f"no step limits for robot {spec.name!r}", "robot")
        self.spec = spec
        self.config = config or STEP_CONFIGS.get(spec.name, StepConfig())
        self.alarm_fpr = self.config.alarm_fpr
        self.alarm_threshold = self.config.alarm_threshold
        self.capture_point_reflex = self.config.capture_point_reflex
        self.limits = STEP_LIMITS[spec.name]
        gains = gains_for(spec.name)
        self.controller = StandingQP(
            spec,
            replace(
                gains,
                dcm_gain=self.config.dcm_gain,
                torsion_limit=self.config.torsion_limit,
                contact_wrench_cone=self.config.contact_wrench_cone,
                polygon_zmp=self.config.polygon_zmp,
                joint_limits=self.config.joint_limits,
                joint_limit_braking_radps2=self.config.joint_limit_braking_radps2,
                cmp_margin_m=self.config.cmp_margin_m,
            ),
            solver=solver,
        )
        model = self.controller.model
        self._data = model.createData()
        self._q_ref = standing_configuration(spec, model)
        self._sole_frames = [model.getFrameId(sole.frame) for sole in spec.soles]
        self._weight_n = robot_mass_kg(spec) * GRAVITY_MPS2
        self._touchdown_n = self.config.touchdown_fraction * self._weight_n  # a sole loaded past it bears weight
        self._sides = {sole.frame: (1.0 if sole.side == "left" else -1.0) for sole in spec.soles}
        self._soles = {sole.frame: sole for sole in spec.soles}
        self._order = [sole.frame for sole in spec.soles]  # the measured wrenches' order
        self._contacts: dict[str, SoleContact] = {c.name: c for c in self.controller.formulation.contacts}
        c = self.config
        self._swing_tasks = {
            name: FrameTask(contact.frame_id, c.swing_weight, c.swing_kp, c.swing_kd, name=f"swing {name}")
            for name, contact in self._contacts.items()
        }
        self.guard = GuardedQP(self.controller)
        self.engaged_s: float | None = None
        self.steps: list[StepPlan] = []
        self.touchdowns_s: list[float] = []
        self.phase = Phase.STANDING
        self._swing: tuple[StepPlan, SwingTrajectory, float] | None = None
        self._aired_touchdown = False  # the last touchdown made with its sole in the air
        self._xi_engaged: np.ndarray | None = None
        self._phase_s = 0.0
        self._unloaded_s: dict[str, float] = {}  # since when each sole has been unloaded [s]
        # The second stage's controller, built only when it can engage (a Pinocchio model of its own).
        self._crouch = CrouchFallback(spec) if self.config.crouch_tilt_deg is not None else None
        self.crouched_s: float | None = None  # when the crouch took over, if it did
        self.unknown_load_ticks = 0  # ticks whose sole forces were not finite: no phase change on them
        self._alarm: Alarm | None = None
        self._warm_up()
        self.controller.reset(self._q_ref)
        self.guard.reset(self._q_ref)

    def _warm_up(self) -> None:
        """Build the solver workspaces of both single-support configurations now, so that the
        ticks that switch contacts do not pay for them."""
        f = self.controller.formulation
        for name, task in self._swing_tasks.items():
            (contact,) = f.change(remove=(name,), add=(task,))
            self.controller.prepare()
            # The other contact order: double support after this foot's step.
            f.change(remove=(task.name,), add=(contact,))
            self.controller.prepare()
        # Both soles went out and back in turn: the contacts are in their first order again.

    @property
    def failures(self) -> int:
        """Failed solves since construction (each gave the safe command)."""
        return self.guard.failures

    # -- state -------------------------------------------------------------------------------
    def _feet(self, q: np.ndarray, normal_n: np.ndarray) -> tuple[Foot, Foot]:
        model, data = self.controller.model, self._data
        # The joints' placements and the two soles' frames only, not every frame of the model
        # (framesForwardKinematics: the same numbers; a replanning tick 162 -> 151 us p50).
        pin.forwardKinematics(model, data, q)
        feet = []
        for k, name in enumerate(self._order):
            placement = pin.updateFramePlacement(model, data, self._contacts[name].frame_id)
            yaw = math.atan2(placement.rotation[1, 0], placement.rotation[0, 0])
            sole = self._soles[name]
            feet.append(
                Foot(
                    name,
                    placement.translation[:2].copy(),
                    yaw,
                    sole.length_m,
                    sole.width_m,
                    self._sides[name],
                    float(normal_n[k]),
                )
            )
        return feet[0], feet[1]

    def _capture_point(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, float]:
        model, data = self.controller.model, self._data
        com = pin.centerOfMass(model, data, q, v)
        height = max(float(com[2]) - float(self.controller.com_task.ground_z_m), 0.05)
        omega = math.sqrt(GRAVITY_MPS2 / height)
        return com[:2] + data.vcom[0][:2] / omega, omega

    # -- fallback interface ----------------------------------------------------------------------
    def engage(self, tick: Tick, alarm: Alarm) -> None:
        require_finite(tick, self.name)  # before the formulation is touched
        f = self.controller.formulation
        # A second engagement starts from standing (one rebuild for what it puts back).
        swinging = [task.name for task in self._swing_tasks.values() if task in f.tasks]
        active = [c.name for c in f.contacts]
        put_back = [self._contacts[name] for name in self._swing_tasks if name not in active]
        if swinging or put_back:
            f.change(remove=swinging, add=put_back)
        # The standing posture where the robot stands, not at the origin facing +x.
        q_ref = standing_reference_at(self.controller.model, self._data, self._q_ref, tick.q, self._sole_frames)
        self.controller.reset(q_ref)
        self.controller.set_support(tick.q)
        self.guard.reset(q_ref)
        self.engaged_s = tick.time_s
        self.steps, self.touchdowns_s = [], []
        self.crouched_s, self._alarm = None, alarm
        self.phase = Phase.WAITING
        self._phase_s = tick.time_s
        self._unloaded_s = {}
        self._aired_touchdown = False
        self._xi_engaged = self._capture_point(tick.q, tick.v)[0]
        # A sole already off the floor and unloaded (the loop's QP had released it, or the push
        # lifted it) is no contact to stand on: it steps at once, from where it is. Made a
        # contact again, the QP asked it for the weight the ground did not give.
        lifted = self._lifted_now(tick)
        if lifted is not None:
            self._start_step(tick, only=lifted)

    def _lifted_now(self, tick: Tick) -> str | None:
        """A sole unloaded (under ``touchdown_fraction`` of the weight) while the other bears it,
        its lowest corner over LIFTED_CLEARANCE_M above the other's, on this tick; else None
        (and None on non-finite loads: nothing is known of them)."""
        loads = tick.state().sole_wrenches[:, 2]
        if not np.isfinite(loads).all():
            return None
        for k, name in enumerate(self._order):
            unloaded = float(loads[k]) < self._touchdown_n <= float(loads[1 - k])
            if unloaded and self.controller.sole_clearance_m(name, tick.q) > LIFTED_CLEARANCE_M:
                return name
        return None

    def _start_step(self, tick: Tick, only: str | None) -> None:
        c = self.config
        feet = self._feet(tick.q, self._loads(tick))
        xi, omega = self._capture_point(tick.q, tick.v)
        heading = heading_rad(self._data.oMi[1].rotation)  # the base's, after _feet's kinematics
        plan = plan_step(
            feet, xi, omega, c.swing_s, self.limits, only=only, overshoot_m=c.overshoot_m, heading_rad=heading
        )
        swing_foot = next(f for f in feet if f.name == plan.swing)
        # The swing ends just under the ground: the soles' mean height (the CoM task's), unless
        # the swing sole starts off the floor, whose height that mean would count (a swing aimed
        # 4 cm over the floor, its contact put back in the air at the grace's end): then the floor
        # under the stance sole. (The stance sole's lowest corner for every step floored a safe
        # lateral push that the mean saves, G1 at 269 deg and 0.90x: a step 2 ms later, then
        # another chain of steps.)
        if self._aired_touchdown:
            # The mean as the soles stand now: the CoM task's was set at a touchdown made with the
            # sole still in the air at its grace's end, and counted it (the next swing aimed 4 cm
            # over the floor). After any other touchdown the mean is kept: read at every lift-off
            # instead, it moved by a few mm on tilted soles and lost 3 of 58 lateral pushes.
            self.controller.set_support(tick.q)
            self._aired_touchdown = False
        ground = float(self.controller.com_task.ground_z_m)
        if self.controller.sole_clearance_m(plan.swing, tick.q) > LIFTED_CLEARANCE_M:
            ground = self.controller.lowest_corner_z(plan.stance, tick.q)
        start = np.array([*swing_foot.center, ground])
        placement = self._data.oMf[self._contacts[plan.swing].frame_id]
        start[2] = float(placement.translation[2])
        end = np.array([*plan.landing, ground - 0.005])  # aim a little under the ground: meet it
        trajectory = SwingTrajectory(
            start, end, c.swing_s, c.clearance_m, horizontal_fraction=c.swing_horizontal_fraction
        )
        task = self._swing_tasks[plan.swing]
        yaw = plan.yaw_rad
        task.rotation_ref = np.array(
            [[math.cos(yaw), -math.sin(yaw), 0.0], [math.sin(yaw), math.cos(yaw), 0.0], [0.0, 0.0, 1.0]]
        )
        task.position_ref, task.velocity_ref, task.acceleration_ref = trajectory.at(0.0)
        self.controller.formulation.change(remove=(plan.swing,), add=(task,))  # one rebuild
        self.controller.set_support(tick.q)  # the stance sole alone
        self.steps.append(plan)
        self._unloaded_s = {}
        self._swing = (plan, trajectory, tick.time_s)
        self.phase = Phase.SWING

    def _replan(self, tick: Tick, plan: StepPlan, trajectory: SwingTrajectory, remaining_s: float) -> SwingTrajectory:
        """The landing point again from the capture point now, ``remaining_s`` before touchdown."""
        feet = self._feet(tick.q, self._loads(tick))
        xi, omega = self._capture_point(tick.q, tick.v)
        swing = next(f for f in feet if f.name == plan.swing)
        stance = next(f for f in feet if f.name == plan.stance)
        heading = heading_rad(self._data.oMi[1].rotation)
        updated = plan_for(swing, stance, xi, omega, remaining_s, self.limits, self.config.overshoot_m, heading)
        # The sole keeps the orientation it lifted off to (its task's reference): the plan says so,
        # not the heading of this replan.
        updated = replace(updated, yaw_rad=plan.yaw_rad)
        self.steps[-1] = updated
        end = np.array([*updated.landing, trajectory.end[2]])
        return replace(trajectory, end=end)

    def _touch_down(self, tick: Tick, aired: bool = False) -> None:
        """The swing sole a contact again; ``aired``: it is still over GRACE_CLEARANCE_M up (the
        grace's end), so the support's ground counts it until the next lift-off reads it anew."""
        assert self._swing is not None
        self._aired_touchdown = aired
        plan = self._swing[0]
        self.controller.formulation.change(
            remove=(self._swing_tasks[plan.swing].name,), add=(self._contacts[plan.swing],)
        )
        self.controller.set_support(tick.q)
        self.touchdowns_s.append(tick.time_s)
        self._swing = None
        self.phase = Phase.LANDED
        self._phase_s = tick.time_s

    def _loads(self, tick: Tick) -> np.ndarray:
        """The soles' normal forces [N], left then right; an unknown (non-finite) one as 0 (the
        planner's tie-break reads them)."""
        normal = tick.state().sole_wrenches[:, 2]
        return np.where(np.isfinite(normal), normal, 0.0)

    def _update_phase(self, tick: Tick, loads_known: bool = True) -> None:
        """The phase's next decision; with ``loads_known`` False (a non-finite sole force) none
        that reads the loads: no touchdown by load, no unloaded trailing or lifted sole."""
        c = self.config
        if self.phase is Phase.SWING and self._swing is not None:
            plan, trajectory, start = self._swing
            elapsed = tick.time_s - start
            if elapsed < c.replan_fraction * c.swing_s:
                trajectory = self._replan(tick, plan, trajectory, c.swing_s - elapsed)
                self._swing = (self.steps[-1], trajectory, start)
                plan = self.steps[-1]
            task = self._swing_tasks[plan.swing]
            task.position_ref, task.velocity_ref, task.acceleration_ref = trajectory.at(elapsed)
            load = float(tick.state().sole_wrenches[self._order.index(plan.swing), 2]) if loads_known else 0.0
            # Its lowest corner over the stance sole's (the frame's height over the soles' mean
            # counted a tilted stance sole's rise as the swing sole's descent), read only once the
            # swing's time is up: it costs a forward kinematics pass.
            ended = elapsed >= c.swing_s
            clearance = self.controller.sole_clearance_m(plan.swing, tick.q) if ended else math.inf
            low = ended and clearance < LANDED_CLEARANCE_M
            landed = elapsed > 0.5 * c.swing_s and (load > self._touchdown_n or low)
            late = elapsed > c.swing_s + c.touchdown_grace_s
            # At the grace's end a sole still in the air is not made a contact (the QP asked 417 N
            # of a sole measuring 0): its swing holds the landing under the floor until it meets
            # it, for one grace more at most.
            hovering = clearance > GRACE_CLEARANCE_M and elapsed <= c.swing_s + 2 * c.touchdown_grace_s
            if landed or (late and not hovering):
                self._touch_down(tick, aired=ended and clearance > GRACE_CLEARANCE_M)
        elif self.phase is Phase.WAITING:
            xi, _ = self._capture_point(tick.q, tick.v)
            moved = self._xi_engaged is not None and float(np.linalg.norm(xi - self._xi_engaged)) > c.wait_motion_m
            if moved or not self._inside_support(xi):
                self._start_step(tick, None)
            elif tick.time_s - self._phase_s >= c.wait_s:
                # The capture point stayed in: no step is needed. Standing still steps if a push
                # moves it out later.
                self.phase = Phase.STANDING
        elif self.phase is Phase.LANDED and loads_known and self._settled(tick):
            # (Unknown loads: the next step, or standing, waits; it depends on the trailing sole's.)
            last = self.steps[-1].swing
            trailing = next(name for name in self._order if name != last)
            load = float(tick.state().sole_wrenches[self._order.index(trailing), 2])
            unloaded = load < self._touchdown_n
            if len(self.steps) < c.max_steps and (unloaded or not self._captured(tick, c.capture_margin_m)):
                last = self.steps[-1].swing
                other = next(name for name in self._order if name != last)
                self._start_step(tick, only=other)
            else:
                self.phase = Phase.STANDING
        elif self.phase is Phase.STANDING and len(self.steps) < c.max_steps:
            if not self._captured(tick):
                self._start_step(tick, None)  # pushed out again (an incipient push keeps pushing)
            elif loads_known and (lifted := self._lifted(tick)) is not None:
                self._start_step(tick, only=lifted)

    def _settled(self, tick: Tick) -> bool:
        """Whether the double support after a touchdown has lasted long enough to judge the next
        step: ``settle_s``, or ``prompt_step_s`` with the capture point outside the support."""
        c, landed_for = self.config, tick.time_s - self._phase_s
        if landed_for >= c.settle_s:
            return True
        return c.prompt_step_s is not None and landed_for >= c.prompt_step_s and not self._captured(tick)

    def _lifted(self, tick: Tick) -> str | None:
        """A sole that has carried less than ``touchdown_fraction`` of the weight for ``settle_s``
        while standing after a step (the robot is on one foot though both are in the QP's
        support), else None."""
        c = self.config
        if not self.steps:
            return None
        loads = tick.state().sole_wrenches[:, 2]
        for k, name in enumerate(self._order):
            if float(loads[k]) >= self._touchdown_n:
                self._unloaded_s.pop(name, None)
            elif tick.time_s - self._unloaded_s.setdefault(name, tick.time_s) >= c.settle_s:
                return name
        return None

    def _captured(self, tick: Tick, margin_m: float = 0.0) -> bool:
        """Whether the capture point is inside the support box, at least ``margin_m`` [m] in."""
        return self._inside_support(self._capture_point(tick.q, tick.v)[0], margin_m)

    def _inside_support(self, xi: np.ndarray, margin_m: float = 0.0) -> bool:
        if self.config.capture_polygon:
            x, y = xi.tolist()
            return signed_distance_to_edges(self.controller.support_edges, x, y) >= margin_m
        box = self.controller.com_task.support_box
        return bool(np.all(xi >= box[0] + margin_m) and np.all(xi <= box[1] - margin_m))

    def command(self, tick: Tick) -> np.ndarray:
        if self.engaged_s is None or self._alarm is None:
            raise InvalidConfigError("the step fallback commands only once engaged", "engage")
        require_finite(tick, self.name)  # a NaN reading changes no phase, contact or plan
        crouch = self._crouch
        if crouch is not None and self.phase is not Phase.CROUCH and self._lost(tick.q):
            self.phase = Phase.CROUCH
            self.crouched_s = tick.time_s
            crouch.engage(tick, self._alarm)
        if crouch is not None and self.phase is Phase.CROUCH:
            return crouch.command(tick)
        known = bool(np.isfinite(tick.state().sole_wrenches[:, 2]).all())
        if not known:
            self.unknown_load_ticks += 1
        # A NaN sole force read as unloaded stepped a standing robot: on a tick whose loads are
        # unknown no decision reads them, but the swing goes on and touches down by its height or
        # its time, and the capture point still steps (skipping the whole tick left a robot on one
        # leg with its swing frozen in the air while one load cell failed).
        self._update_phase(tick, known)
        return self.guard.command(tick.q, tick.v)

    def _lost(self, q: np.ndarray) -> bool:
        """Whether the base has tilted past ``crouch_tilt_deg`` from upright (q: Pinocchio's,
        the base quaternion x, y, z, w at q[3:7])."""
        limit = self.config.crouch_tilt_deg
        if limit is None:
            return False
        x, y = float(q[3]), float(q[4])
        up = 1.0 - 2.0 * (x * x + y * y)  # the base z-axis' world z component: cos(tilt)
        return up < math.cos(math.radians(limit))

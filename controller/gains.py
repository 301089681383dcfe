"""Gains and weights of the standing QP, one documented config per robot."""

from __future__ import annotations

from dataclasses import dataclass

from controller.config_checks import check_field_types, check_non_negative
from robots.errors import InvalidConfigError


@dataclass(frozen=True)
class StandingGains:
    """Tasks, weights and contact model of :class:`~controller.standing_qp.StandingQP`.

    Attributes
    ----------
    rate_hz: controller rate [Hz]; the torque is held between ticks.
    dcm_gain: k in xi_dot = -k (xi - xi_ref) [1/s]: capture-point (DCM) feedback toward the
        support polygon's centre.
    com_height_kp, com_height_kd: CoM height PD [1/s^2], [1/s].
    torso_kp, torso_kd: torso orientation PD [1/s^2], [1/s].
    posture_kp, posture_kd: joint posture PD [1/s^2], [1/s].
    foot_kd: damping of the feet's residual velocity [1/s].
    com_weight, torso_weight, posture_weight, force_weight: task weights (relative).
    friction: linearised friction coefficient used in the QP (below the simulated one).
    min_normal_force_n: minimum normal force per sole [N].
    cop_margin: fraction of the sole half-size the CoP may use (0..1].
    zmp_margin_m: the desired ZMP stays this far inside the support box [m].
    cmp_margin_m: how far outside that box the desired CoM acceleration may put its pivot (the
        centroidal moment pivot) [m]. 0 for standing; a recovery controller asks for more than the
        soles can give and lets the QP find it in angular momentum (the hip strategy).
    torsion_limit: bound each sole's yaw torque by what friction over the sole can hold,
        |tz| <= mu r fz (r: two thirds of the smaller CoP half-size, the friction torque of a
        uniformly loaded disc inscribed in the sole). Off in a bare ``StandingGains()``, on in
        both robots' gains (:func:`gains_for`; the calibration module,
        data sets and shipped models were made with it): without it an abrupt push off the
        sagittal plane spun the soles on the ground (Talos's diagonal thresholds 18-41 % lower,
        G1's 1.5-1.9x lower); the stepping controller has it on too (a single stance sole asked
        for more yaw torque than it holds spins on the ground).
    contact_wrench_cone: bound each sole's yaw torque also by what forces at the sole's corners can
        make with the CoP and the tangential force where they are (the rectangle's contact
        wrench cone, :class:`~controller.contacts.SoleContact`): without it the rows bound the
        forces, the CoP and the yaw torque each on its own and accept wrenches no sole makes
        (24 of the 32 vertices of Talos's accepted set, all 32 of G1's). Off for standing (the
        calibration module, data sets and shipped models were made without it); the stepping
        controller turns it on (``StepConfig.contact_wrench_cone``).
    polygon_zmp: put the CoM task's desired ZMP at the support polygon's nearest point (the
        loaded soles' hull, each sole shrunk by ``zmp_margin_m``) rather than clamping it to the
        polygon's bounding box; the CMP margin is then not used. Off for standing (the recorded
        data were made with the box) and for stepping (``StepConfig.polygon_zmp``, whose CMP
        margin lets the upper body help).
    joint_limits: bound each joint's acceleration so that braking at
        ``joint_limit_braking_radps2`` still stops it inside its position range (soft bounds,
        :class:`controller.tasks.JointPositionLimits`). Off for standing (the recorded data were
        made without them); the stepping controller turns them on.
    joint_limit_weight: the cost weight of going past those bounds.
    joint_limit_braking_radps2: the deceleration those bounds brake a joint with [rad/s^2].
    sole_hold_weight, sole_hold_kp, sole_hold_kd: the task that holds a released sole's foot
        where it was (:meth:`~controller.standing_qp.StandingQP.release_sole`): weight and PD
        [1/s^2], [1/s] (the stepping controller's default swing-foot values, its Talos ones).
    """

    rate_hz: float = 500.0
    dcm_gain: float = 3.0
    com_height_kp: float = 100.0
    com_height_kd: float = 20.0
    torso_kp: float = 100.0
    torso_kd: float = 20.0
    posture_kp: float = 30.0
    posture_kd: float = 10.0
    foot_kd: float = 20.0
    com_weight: float = 1.0
    torso_weight: float = 0.3
    posture_weight: float = 1e-3
    force_weight: float = 1e-6
    friction: float = 0.5
    min_normal_force_n: float = 5.0
    cop_margin: float = 0.9
    zmp_margin_m: float = 0.01
    cmp_margin_m: float = 0.0
    torsion_limit: bool = False
    contact_wrench_cone: bool = False
    polygon_zmp: bool = False
    joint_limits: bool = False
    joint_limit_weight: float = 100.0
    joint_limit_braking_radps2: float = 50.0
    sole_hold_weight: float = 10.0
    sole_hold_kp: float = 400.0
    sole_hold_kd: float = 40.0

    def __post_init__(self) -> None:
        check_field_types(self)  # NaN, infinities and strings refused by name (NaN gains failed every solve)
        for name in ("rate_hz", "dcm_gain", "com_weight", "friction"):
            if not getattr(self, name) > 0:
                raise InvalidConfigError(f"{name} must be positive", name)
        # Negative damping made the robot fall; a negative f_min let the soles pull on the ground.
        check_non_negative(
            self,
            (
                "com_height_kp",
                "com_height_kd",
                "torso_kp",
                "torso_kd",
                "posture_kp",
                "posture_kd",
                "foot_kd",
                "torso_weight",
                "posture_weight",
                "force_weight",
                "min_normal_force_n",
                "zmp_margin_m",
                "cmp_margin_m",
                "joint_limit_weight",
                "sole_hold_weight",
                "sole_hold_kp",
                "sole_hold_kd",
            ),
        )
        if not self.joint_limit_braking_radps2 > 0:
            raise InvalidConfigError("joint_limit_braking_radps2 must be positive", "joint_limit_braking_radps2")
        if not 0 < self.cop_margin <= 1:
            raise InvalidConfigError("cop_margin must be in (0, 1]", "cop_margin")


GAINS: dict[str, StandingGains] = {
    # 90 kg, CoM 0.88 m: TSID-like weights (CoM 1, posture 1e-3).
    "talos": StandingGains(torsion_limit=True),
    # 33 kg, CoM 0.67 m, short feet (0.17 m): a tighter ZMP margin.
    "g1": StandingGains(zmp_margin_m=0.008, torsion_limit=True),
}


def gains_for(robot: str) -> StandingGains:
    try:
        return GAINS[robot]
    except KeyError:
        raise InvalidConfigError(f"no standing gains for robot {robot!r}", "robot") from None

"""The Pinocchio whole-body model: what a robot state means for balance.

From a :class:`~models.state.RobotState` it computes the CoM and its velocity, the CoM relative to
the mid-sole point, per-sole CoP and the overall ZMP from measured wrenches, the contact point,
the support polygon, the instantaneous capture point and the margins of ZMP and capture point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from models.capture_point import capture_point
from models.contact_point import contact_point
from models.linalg import cross3, heading_rad
from models.state import RobotState
from models.support_polygon import SupportPolygon
from robots.errors import InvalidConfigError
from robots.numbers import finite_float
from robots.pinocchio_model import actuated_joint_names, build_pinocchio_model
from robots.spec import RobotSpec, check_spec


@dataclass(frozen=True)
class WholeBodyConfig:
    """Thresholds of the contact logic.

    contact_force_n: a sole carries load when its normal force exceeds this [N].
    corner_contact_tolerance_m: a loaded sole's corner touches the ground when it is within this
        height of the lowest loaded corner [m]; all four touching means the sole is flat.
    """

    contact_force_n: float = 10.0
    corner_contact_tolerance_m: float = 0.004

    def __post_init__(self) -> None:
        for name in ("contact_force_n", "corner_contact_tolerance_m"):
            value = getattr(self, name)  # NaN loaded no sole ever: the ZMP stayed the CoM's projection
            if not (finite_float(value) is not None and value > 0):
                raise InvalidConfigError(f"{name} must be a finite positive number, got {value!r}", name)


@dataclass(frozen=True)
class BalanceState:
    """Balance quantities of one state. Positions in the world frame [m] unless named otherwise.

    The mid-sole frame has its origin halfway between the two sole frames, its x axis along the
    floating base's heading and z up: the paper's "world frame between the toes". Its height,
    the mean of the two soles', is the "ground" of the ZMP's plane, the capture point's
    pendulum and the ``com_z_m`` feature: the floor while both soles are on it, half a lifted
    sole's height above it otherwise (a swing, a fall that lifts a foot). There the ZMP is off
    the floor's centre of pressure by that height times the horizontal over the normal force
    (a trial measured 6-9 mm in G1's swing, 9-40 mm while Talos tipped before a fall); the
    networks were trained on the same definition. The heading is the base's, not the soles'
    mean: when a falling robot's feet spin apart (seen: one foot yawed by +112 deg, the other
    by -68 deg) the soles' mean heading flips
    by pi from one sample to the next, while the pelvis turns smoothly; standing, the two agree
    to the hip yaw. See :func:`heading_rad`.
    """

    time_s: float
    com: np.ndarray  # (3,)
    com_velocity: np.ndarray  # (3,) [m/s]
    midsole: np.ndarray  # (3,) origin of the mid-sole frame
    midsole_yaw_rad: float
    com_in_midsole: np.ndarray  # (3,) CoM in the mid-sole frame
    com_velocity_in_midsole: np.ndarray  # (3,) [m/s]
    sole_positions: np.ndarray  # (2, 3) left, right sole frame origins
    sole_normal_forces_n: np.ndarray  # (2,)
    sole_cops: np.ndarray  # (2, 3) per-sole CoP, NaN for an unloaded sole
    sole_flat: np.ndarray  # (2,) bool: loaded with all four corners on the ground
    zmp: np.ndarray  # (3,) on the mid-sole frame's plane (see above); the CoM projection when nothing is loaded
    contact_point: np.ndarray  # (3,) ZMP while the loaded soles are flat, else the rotation edge
    support_polygon: SupportPolygon
    in_contact: bool
    capture_point: np.ndarray  # (2,)
    zmp_margin_m: float  # signed distance of the ZMP to the support polygon's edge (+ inside)
    capture_point_margin_m: float
    torso_pitch_rad: float
    torso_pitch_rate_radps: float
    sagittal_q_rad: np.ndarray  # hip, knee, ankle pitch of the left then the right leg
    sagittal_v_radps: np.ndarray
    # Torso roll (ZYX angles in the mid-sole frame) and its rate about the mid-sole frame's x axis.
    torso_roll_rad: float
    torso_roll_rate_radps: float
    frontal_q_rad: np.ndarray  # hip and ankle roll of the left then the right leg
    frontal_v_radps: np.ndarray


class WholeBodyModel:
    """Pinocchio model of one robot, updated from robot states."""

    def __init__(self, spec: RobotSpec, config: WholeBodyConfig | None = None) -> None:
        if config is not None and not isinstance(config, WholeBodyConfig):
            raise InvalidConfigError(f"config must be a WholeBodyConfig, got {type(config).__name__}", "config")
        self.spec = check_spec(spec)
        self.config = config or WholeBodyConfig()
        self.model = build_pinocchio_model(spec)
        self.data = self.model.createData()
        self.joint_names = actuated_joint_names(self.model)
        self.mass_kg = float(sum(inertia.mass for inertia in self.model.inertias))
        self._sole_frames = [self.model.getFrameId(s.frame) for s in spec.soles]
        self._torso_frame = self.model.getFrameId(spec.torso_link)
        if self._torso_frame >= len(self.model.frames):
            raise InvalidConfigError(f"URDF has no link {spec.torso_link!r}", "torso_link")
        self._corners = [np.array([[x, y, 0.0] for x, y in s.corners_local()]) for s in spec.soles]
        joints = [self.model.joints[self.model.getJointId(n)] for n in spec.sagittal_joints]
        self._sagittal_q = np.array([j.idx_q for j in joints])
        self._sagittal_v = np.array([j.idx_v for j in joints])
        frontal = [self.model.joints[self.model.getJointId(n)] for n in spec.frontal_joints]
        self._frontal_q = np.array([j.idx_q for j in frontal])
        self._frontal_v = np.array([j.idx_v for j in frontal])

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    def joint_index(self, name: str) -> int:
        """Index of an actuated joint in ``joint_names`` (and in ``tau``)."""
        return self.joint_names.index(name)

    def update(self, state: RobotState, validate: bool = True) -> BalanceState:
        """Compute the balance quantities of ``state``."""
        if validate:
            state.validate(self.nq, self.nv)
        model, data = self.model, self.data
        com = pin.centerOfMass(model, data, state.q, state.v).copy()
        com_velocity = data.vcom[0].copy()
        pin.updateFramePlacements(model, data)
        soles = [data.oMf[f] for f in self._sole_frames]
        sole_positions = np.array([s.translation for s in soles])

        # Mid-sole frame: between the soles, on the ground, along the base's heading.
        midsole = sole_positions.mean(axis=0)
        yaw = heading_rad(data.oMi[1].rotation)
        ground = float(midsole[2])
        cy, sy = np.cos(yaw), np.sin(yaw)
        to_midsole = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
        com_in_midsole = to_midsole @ (com - midsole)
        com_velocity_in_midsole = to_midsole @ com_velocity

        # Per-sole CoP and the overall ZMP from the measured wrenches.
        wrenches = state.sole_wrenches
        normal = wrenches[:, 2].copy()
        loaded = normal > self.config.contact_force_n
        cops = np.full((2, 3), np.nan)
        force_world = np.zeros(3)
        torque_world = np.zeros(3)
        corners_world = []
        for k, sole in enumerate(soles):
            f_local, t_local = wrenches[k, :3], wrenches[k, 3:]
            rotation, origin = sole.rotation, sole.translation
            f = rotation @ f_local
            force_world += f
            torque_world += rotation @ t_local + cross3(origin, f)
            corners_world.append(origin + self._corners[k] @ rotation.T)
            if loaded[k]:
                cop_local = np.array([-t_local[1] / f_local[2], t_local[0] / f_local[2], 0.0])
                cops[k] = origin + rotation @ cop_local
        in_contact = bool(loaded.any())
        if in_contact and force_world[2] > 0:
            zmp = np.array(
                [
                    (ground * force_world[0] - torque_world[1]) / force_world[2],
                    (torque_world[0] + ground * force_world[1]) / force_world[2],
                    ground,
                ]
            )
        else:
            zmp = np.array([com[0], com[1], ground])

        # Support polygon and contact point from the corners of the loaded soles.
        contact = contact_point(loaded, normal, corners_world, cops, zmp, self.config.corner_contact_tolerance_m)
        contact_point_world = np.array(contact.point)
        flat = np.array([on_ground is not None and all(on_ground) for on_ground in contact.on_ground])
        if in_contact:
            touching = [
                corners_world[k][np.array(on_ground), :2] for k, on_ground in enumerate(contact.on_ground) if on_ground
            ]
            polygon = SupportPolygon.from_points(np.vstack(touching))
        else:
            polygon = SupportPolygon.from_points(np.vstack(corners_world)[:, :2])

        icp = capture_point(com, com_velocity, ground)

        torso = data.oMf[self._torso_frame].rotation
        torso_heading = to_midsole @ torso
        pitch = float(np.arctan2(-torso_heading[2, 0], np.hypot(torso_heading[0, 0], torso_heading[1, 0])))
        omega = pin.getFrameVelocity(model, data, self._torso_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).angular
        omega_heading = to_midsole @ omega
        pitch_rate = float(omega_heading[1])
        roll = float(np.arctan2(torso_heading[2, 1], torso_heading[2, 2]))

        return BalanceState(
            time_s=float(state.time_s),
            com=com,
            com_velocity=com_velocity,
            midsole=midsole,
            midsole_yaw_rad=yaw,
            com_in_midsole=com_in_midsole,
            com_velocity_in_midsole=com_velocity_in_midsole,
            sole_positions=sole_positions,
            sole_normal_forces_n=normal,
            sole_cops=cops,
            sole_flat=flat,
            zmp=zmp,
            contact_point=contact_point_world,
            support_polygon=polygon,
            in_contact=in_contact,
            capture_point=icp,
            zmp_margin_m=polygon.signed_distance(zmp[:2]),
            capture_point_margin_m=polygon.signed_distance(icp),
            torso_pitch_rad=pitch,
            torso_pitch_rate_radps=pitch_rate,
            sagittal_q_rad=state.q[self._sagittal_q].copy(),
            sagittal_v_radps=state.v[self._sagittal_v].copy(),
            torso_roll_rad=roll,
            torso_roll_rate_radps=float(omega_heading[0]),
            frontal_q_rad=state.q[self._frontal_q].copy(),
            frontal_v_radps=state.v[self._frontal_v].copy(),
        )

"""Build the Pinocchio model of a robot from its spec, and its nominal standing configuration."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from robots.data_path import robot_file
from robots.errors import InvalidConfigError
from robots.spec import RobotSpec, check_spec


@lru_cache(maxsize=8)
def _cached_model(spec: RobotSpec) -> pin.Model:
    model = pin.buildModelFromUrdf(str(robot_file(spec.urdf)), pin.JointModelFreeFlyer())
    for sole in spec.soles:
        if model.existFrame(sole.frame):
            continue
        if sole.offset_m is None:
            raise InvalidConfigError(f"URDF has no frame {sole.frame!r} and the sole spec gives no offset_m", "soles")
        parent = model.getFrameId(sole.parent_link)
        if parent >= len(model.frames):
            raise InvalidConfigError(f"URDF has no link {sole.parent_link!r}", "soles")
        parent_frame = model.frames[parent]
        placement = parent_frame.placement * pin.SE3(np.eye(3), np.array(sole.offset_m))
        model.addFrame(pin.Frame(sole.frame, parent_frame.parentJoint, parent, placement, pin.FrameType.OP_FRAME))
    _check_names(spec, model)
    # Reflected rotor inertia: the same value is given to MuJoCo's joints.
    model.armature[6:] = spec.armature_kgm2
    return model


def _check_names(spec: RobotSpec, model: pin.Model) -> None:
    """The spec's links and joints are the URDF's, each refused by its field: a typo gave an
    IndexError in the features, or a scene error that named the URDF."""
    links = [(spec.torso_link, "torso_link")] + [(link, "push_links") for link in spec.push_links]
    for link, field in links:
        if not model.existBodyName(link):
            raise InvalidConfigError(f"{field}: the URDF has no link {link!r}", field)
    for joint in (*spec.sagittal_joints, *spec.frontal_joints):
        if not model.existJointName(joint) or model.joints[model.getJointId(joint)].nv != 1:
            raise InvalidConfigError(f"legs: the URDF has no one-dof joint {joint!r}", "legs")
    left, right = (model.frames[model.getFrameId(sole.frame)].parentJoint for sole in spec.soles)
    if left == right:  # both soles on one foot: a support polygon of one sole, read as two
        raise InvalidConfigError(
            f"the two sole frames move with the same joint {model.names[left]!r}: one sole per foot", "soles"
        )


def build_pinocchio_model(spec: RobotSpec) -> pin.Model:
    """A free-flyer Pinocchio model of the robot, sole frames included (a fresh copy)."""
    return pin.Model(_cached_model(check_spec(spec)))


def robot_mass_kg(spec: RobotSpec) -> float:
    """Total mass of the robot [kg]."""
    return float(sum(inertia.mass for inertia in _cached_model(check_spec(spec)).inertias))


def actuated_joint_names(model: pin.Model) -> tuple[str, ...]:
    """Names of the one-dof joints after the free flyer, in Pinocchio's order."""
    return tuple(model.names[i] for i in range(2, model.njoints))


def standing_configuration(spec: RobotSpec, model: pin.Model | None = None) -> np.ndarray:
    """The nominal standing configuration q (Pinocchio convention), soles flat on z = 0.

    The posture comes from the SRDF reference configuration where the spec names one, then from
    ``spec.posture``; the base is lowered or raised so that the mean sole height is zero and
    levelled so that the soles are flat.
    """
    check_spec(spec)
    model = model or build_pinocchio_model(spec)
    q = pin.neutral(model)
    if spec.srdf is not None:
        pin.loadReferenceConfigurations(model, str(robot_file(spec.srdf, "srdf")), False)
        if spec.srdf_posture not in model.referenceConfigurations:
            raise InvalidConfigError(f"SRDF has no posture {spec.srdf_posture!r}", "srdf_posture")
        q = model.referenceConfigurations[spec.srdf_posture].copy()
    for joint, angle in spec.posture:
        if not model.existJointName(joint):
            raise InvalidConfigError(f"posture names unknown joint {joint!r}", "posture")
        index = model.joints[model.getJointId(joint)].idx_q
        low, high = float(model.lowerPositionLimit[index]), float(model.upperPositionLimit[index])
        if not low <= angle <= high:  # 50 rad was taken
            raise InvalidConfigError(
                f"posture puts {joint} at {angle:g} rad, outside its URDF range [{low:g}, {high:g}]", "posture"
            )
        q[index] = angle
    q[3:7] = (0.0, 0.0, 0.0, 1.0)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    # Level the base so that the mean sole orientation is flat.
    rotations = [data.oMf[model.getFrameId(s.frame)].rotation for s in spec.soles]
    mean_rotation = pin.exp3(0.5 * (pin.log3(rotations[0]) + pin.log3(rotations[1])))
    base = pin.SE3(mean_rotation.T, np.zeros(3))
    q[3:7] = pin.SE3ToXYZQUAT(base)[3:]
    pin.framesForwardKinematics(model, data, q)
    heights = [data.oMf[model.getFrameId(s.frame)].translation[2] for s in spec.soles]
    q[2] -= float(np.mean(heights))
    return q

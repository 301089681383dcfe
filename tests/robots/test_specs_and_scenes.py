from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from robots import TALOS, RobotDataNotFoundError, RobotSpec, UnknownRobotError, load_spec
from robots.pinocchio_model import build_pinocchio_model, standing_configuration
from robots.scene import SOLE_THICKNESS_M, build_scene


def test_unknown_robot_names_the_field() -> None:
    with pytest.raises(UnknownRobotError) as err:
        load_spec("asimo")
    assert err.value.field == "robot"
    assert "asimo" in str(err.value) and "talos" in str(err.value)


def test_missing_urdf_names_the_field() -> None:
    bad = dataclasses.replace(TALOS, urdf="talos_data/robots/no_such_robot.urdf")
    with pytest.raises(RobotDataNotFoundError) as err:
        build_pinocchio_model(bad)
    assert err.value.field == "urdf"
    assert "no_such_robot.urdf" in str(err.value)


def test_joint_counts() -> None:
    assert len(build_scene(load_spec("talos")).joint_names) == 32
    assert len(build_scene(load_spec("g1")).joint_names) == 29


def test_scene_compiles_with_required_options(spec: RobotSpec) -> None:
    scene = build_scene(spec)
    model = scene.model
    pin_model = build_pinocchio_model(spec)
    assert model.opt.timestep == pytest.approx(0.001)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    # Free-floating base and one torque motor per actuated joint, limited to the URDF effort.
    assert model.jnt_type[model.body_jntadr[scene.base_body_id]] == mujoco.mjtJoint.mjJNT_FREE
    assert model.nu == len(scene.joint_names) == pin_model.nv - 6
    for name, actuator in zip(scene.joint_names, scene.actuator_ids, strict=True):
        effort = pin_model.effortLimit[pin_model.joints[pin_model.getJointId(name)].idx_v]
        assert model.actuator_ctrlrange[actuator] == pytest.approx([-effort, effort])
        assert model.actuator_trnid[actuator, 0] == mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    # Same total mass as Pinocchio: MuJoCo did not invent inertia from geoms.
    assert model.body_mass.sum() == pytest.approx(sum(i.mass for i in pin_model.inertias), rel=1e-9)
    # Sole boxes match the spec rectangle.
    for sole, geom in zip(spec.soles, scene.sole_geom_ids, strict=True):
        assert model.geom_size[geom] == pytest.approx([sole.length_m / 2, sole.width_m / 2, SOLE_THICKNESS_M / 2])


def test_the_scenes_joint_friction_is_the_urdfs_and_its_damping_the_specs(spec: RobotSpec) -> None:
    """Read from the URDF here with ElementTree, not through MuJoCo's import: Coulomb friction
    [N m] per joint as the URDF says it (Talos: 1 N m on 20 joints, none on the legs), viscous
    damping the spec's on every actuated joint (the URDF's replaced)."""
    import xml.etree.ElementTree as ET

    from robots.data_path import robot_file

    scene = build_scene(spec)
    model = scene.model
    urdf = {}
    for joint in ET.parse(robot_file(spec.urdf)).getroot().findall("joint"):  # not transmissions' joints
        dynamics = joint.find("dynamics")
        urdf[joint.get("name")] = float(dynamics.get("friction", 0.0)) if dynamics is not None else 0.0
    rubbing = []
    for name, dof in zip(scene.joint_names, scene.dof_adr, strict=True):
        assert model.dof_frictionloss[dof] == urdf[name], name
        assert model.dof_damping[dof] == spec.joint_damping_nms, name
        if urdf[name] > 0:
            rubbing.append(name)
    legs = {joint for leg in spec.legs for joint in dataclasses.astuple(leg)}
    assert not legs & set(rubbing)
    assert len(rubbing) == (20 if spec.name == "talos" else 0)


def test_robot_collides_with_floor_only(spec: RobotSpec) -> None:
    model = build_scene(spec).model
    floor = build_scene(spec).floor_geom_id
    robot_geoms = [g for g in range(model.ngeom) if g != floor]
    # Every body but the massless ones carries collision geometry that meets the floor ...
    colliding_bodies = {
        int(model.geom_bodyid[g]) for g in robot_geoms if model.geom_contype[g] & model.geom_conaffinity[floor]
    }
    # (G1's 0.2 kg waist yaw link has no URDF collision: it sits inside the pelvis.)
    heavy = {b for b in range(1, model.nbody) if model.body_mass[b] > 0.3}
    assert heavy <= colliding_bodies
    # ... and no pair of robot geoms can collide: MuJoCo tests a pair when either geom's contype
    # meets the other's conaffinity; explicit <pair> elements would bypass that.
    contype = model.geom_contype[robot_geoms].astype(np.int64)
    conaffinity = model.geom_conaffinity[robot_geoms].astype(np.int64)
    meets = (contype[:, None] & conaffinity[None, :]) | (conaffinity[:, None] & contype[None, :])
    assert not meets.any()
    assert model.npair == 0


def test_standing_configuration_puts_soles_flat_on_the_ground(spec: RobotSpec) -> None:
    import pinocchio as pin

    model = build_pinocchio_model(spec)
    data = model.createData()
    q = standing_configuration(spec, model)
    pin.framesForwardKinematics(model, data, q)
    for sole in spec.soles:
        placement = data.oMf[model.getFrameId(sole.frame)]
        assert abs(placement.translation[2]) < 1e-3
        assert placement.rotation[:, 2] @ np.array([0, 0, 1]) > np.cos(0.01)


def test_a_name_where_a_spec_belongs_is_refused_by_name() -> None:
    from models.feature_extractor import FeatureExtractor
    from models.whole_body import WholeBodyConfig, WholeBodyModel
    from robots.errors import InvalidConfigError
    from robots.pinocchio_model import robot_mass_kg
    from robots.scene import build_visual_scene

    makers = (WholeBodyModel, FeatureExtractor, build_scene, build_visual_scene, build_pinocchio_model)
    for make in (*makers, standing_configuration, robot_mass_kg):
        with pytest.raises(InvalidConfigError, match="load_spec") as refused:
            make("g1")  # type: ignore[arg-type]
        assert refused.value.field == "spec"
    with pytest.raises(UnknownRobotError):
        load_spec(["talos"])  # type: ignore[arg-type]
    for bad in (
        {"contact_force_n": float("nan")},
        {"corner_contact_tolerance_m": float("inf")},
        {"contact_force_n": "10"},
    ):
        with pytest.raises(InvalidConfigError):
            WholeBodyConfig(**bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("sole_change", "field"),
    [
        ({"length_m": float("inf")}, "length_m"),
        ({"width_m": True}, "width_m"),
        ({"length_m": "0.2"}, "length_m"),
        ({"offset_m": (float("nan"), 0.0, 0.0)}, "offset_m"),
        ({"offset_m": (0.0, 0.0)}, "offset_m"),
    ],
)
def test_a_sole_refuses_nonsense_by_name(sole_change: dict[str, object], field: str) -> None:
    """An infinite sole length built a scene with an infinite sole box; a string raised a TypeError."""
    from robots.errors import InvalidConfigError

    with pytest.raises(InvalidConfigError) as refused:
        dataclasses.replace(TALOS.soles[0], **sole_change)  # type: ignore[arg-type]
    assert refused.value.field == field


def test_a_spec_refuses_a_nan_posture_one_frame_for_both_soles_and_one_leg() -> None:
    """A NaN posture angle made the standing configuration NaN; both soles on one frame and a
    single leg were taken."""
    from robots.errors import InvalidConfigError

    left, _ = TALOS.soles
    for change, field in (
        ({"posture": (("leg_left_4_joint", float("nan")),)}, "posture"),
        ({"posture": (("leg_left_4_joint", "abc"),)}, "posture"),
        ({"soles": (left, dataclasses.replace(left, side="right"))}, "soles"),
        ({"legs": TALOS.legs[:1]}, "legs"),
    ):
        with pytest.raises(InvalidConfigError) as refused:
            dataclasses.replace(TALOS, **change)  # type: ignore[arg-type]
        assert refused.value.field == field, change


def test_a_sole_on_another_joint_than_its_parent_link_is_refused() -> None:
    """Talos's left sole frame hangs on the ankle roll joint; given the link before it as its
    parent, the MuJoCo sole sat 3 cm off Pinocchio's once the ankle rolled."""
    from robots.errors import InvalidConfigError

    soles = (dataclasses.replace(TALOS.soles[0], parent_link="leg_left_5_link"), TALOS.soles[1])
    with pytest.raises(InvalidConfigError, match="leg_left_6_joint") as refused:
        build_scene(dataclasses.replace(TALOS, name="talos-moved-sole", soles=soles))
    assert refused.value.field == "soles"


def test_a_posture_angle_outside_its_joints_range_is_refused() -> None:
    from robots import G1
    from robots.errors import InvalidConfigError

    spec = dataclasses.replace(G1, name="g1-wound-knee", posture=(("left_knee_joint", 50.0),))
    with pytest.raises(InvalidConfigError, match="left_knee_joint at 50 rad, outside its URDF range") as refused:
        standing_configuration(spec)
    assert refused.value.field == "posture"


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"soles": (("left",) * 5, ("right",) * 5)}, "soles"),
        ({"legs": (("x",) * 5, ("y",) * 5)}, "legs"),
        ({"urdf": None}, "urdf"),
        ({"torso_link": ""}, "torso_link"),
        ({"push_links": ("base_link", 3)}, "push_links"),
        ({"imu_frame": 7}, "imu_frame"),
        ({"posture": {"leg_left_4_joint": 0.1}}, "posture"),
    ],
)
def test_a_spec_of_the_wrong_types_is_refused_by_name(change: dict[str, object], field: str) -> None:
    """Plain tuples for the soles raised an AttributeError, a list posture an unhashable-type
    TypeError from the model cache, plain tuples for the legs were taken."""
    from robots.errors import InvalidConfigError

    with pytest.raises(InvalidConfigError) as refused:
        dataclasses.replace(TALOS, name="talos-typed", **change)  # type: ignore[arg-type]
    assert refused.value.field == field


def test_lists_in_a_spec_are_kept_as_tuples() -> None:
    spec = dataclasses.replace(
        TALOS, name="talos-lists", push_links=list(TALOS.push_links), posture=[list(p) for p in TALOS.posture]
    )
    assert spec.push_links == TALOS.push_links and spec.posture == TALOS.posture
    hash(spec)  # the Pinocchio model cache takes it


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"torso_link": "torso_link"}, "torso_link"),  # a typo: Talos's is torso_2_link
        ({"push_links": ("base_link", "arm_left_3")}, "push_links"),
        ({"legs": (dataclasses.replace(TALOS.legs[0], knee_pitch="leg_left_4"), TALOS.legs[1])}, "legs"),
        # Both soles on the left foot: one sole read as two, the support polygon a single foot's.
        ({"soles": (TALOS.soles[0], dataclasses.replace(TALOS.soles[0], side="right", frame="leg_left_6_link"))},
         "soles"),
    ],
)  # fmt: skip
def test_names_that_are_not_the_urdfs_are_refused_by_their_field(change: dict[str, object], field: str) -> None:
    """A knee typo gave an IndexError in the features, a torso typo a scene error naming the URDF,
    both soles on one foot a scene."""
    from robots.errors import InvalidConfigError

    spec = dataclasses.replace(TALOS, name="talos-typo", **change)  # type: ignore[arg-type]
    for build in (build_pinocchio_model, build_scene):
        with pytest.raises(InvalidConfigError) as refused:
            build(spec)
        assert refused.value.field == field


def test_a_sole_given_its_own_fixed_link_as_parent_stands_on_its_sole() -> None:
    """parent_link as the sole frame's own fixed URDF link (Talos's left_sole_link, on the ankle
    joint as the sole is): the ankle's collision box was kept, 4.6 cm into the floor, and the
    robot stood on it instead of on its soles."""
    from models.mujoco_adapter import MujocoStateReader

    soles = tuple(dataclasses.replace(s, parent_link=s.frame) for s in TALOS.soles)
    spec = dataclasses.replace(TALOS, name="talos-sole-links", soles=soles)  # type: ignore[arg-type]
    scene = build_scene(spec)
    model, data = scene.model, scene.make_data()
    MujocoStateReader(scene).write_configuration(data, standing_configuration(spec), np.zeros(model.nv))
    for _ in range(300):
        mujoco.mj_step(model, data)
    touching = {int(g) for c in data.contact[: data.ncon] for g in c.geom} - {scene.floor_geom_id}
    assert data.ncon > 0 and touching == set(scene.sole_geom_ids)

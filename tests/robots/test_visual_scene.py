"""The visual scene (URDF meshes for videos) draws the robot without touching its physics."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from robots import RobotSpec
from robots.pinocchio_model import build_pinocchio_model, standing_configuration
from robots.scene import COLLISION_GROUP, VISUAL_GROUP, Scene, build_scene, build_visual_scene, loadable_mesh

STEPS = 2000  # 2 s: standing, pushed, down on the floor
PUSH_N = 1200.0  # on the torso, forward, for 0.15 s: enough to topple both robots
PUSH_STEPS = (50, 200)


def _geoms_by_name(model: mujoco.MjModel) -> dict[str, int]:
    return {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g): g for g in range(model.ngeom)}


def test_visual_scene_has_the_same_bodies_joints_and_inertias(spec: RobotSpec) -> None:
    physics, visual = build_scene(spec), build_visual_scene(spec)
    a, b = physics.model, visual.model
    assert (a.nbody, a.njnt, a.nq, a.nv, a.nu) == (b.nbody, b.njnt, b.nq, b.nv, b.nu)
    for obj, count in ((mujoco.mjtObj.mjOBJ_BODY, a.nbody), (mujoco.mjtObj.mjOBJ_JOINT, a.njnt)):
        assert [mujoco.mj_id2name(a, obj, i) for i in range(count)] == [
            mujoco.mj_id2name(b, obj, i) for i in range(count)
        ]
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_pos", "body_quat", "body_parentid"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    for field in ("jnt_qposadr", "jnt_dofadr", "jnt_type", "jnt_axis", "jnt_range", "dof_armature", "dof_damping"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert np.array_equal(a.actuator_ctrlrange, b.actuator_ctrlrange)
    assert np.array_equal(a.qpos0, b.qpos0)
    assert physics.joint_names == visual.joint_names
    assert np.array_equal(physics.qpos_adr, visual.qpos_adr) and np.array_equal(physics.dof_adr, visual.dof_adr)
    assert np.array_equal(physics.actuator_ids, visual.actuator_ids)
    assert (physics.base_body_id, physics.torso_body_id) == (visual.base_body_id, visual.torso_body_id)


def test_visual_scene_has_the_same_collision_geoms(spec: RobotSpec) -> None:
    a, b = build_scene(spec).model, build_visual_scene(spec).model
    names_a, names_b = _geoms_by_name(a), _geoms_by_name(b)
    assert set(names_a) <= set(names_b)
    fields = ("geom_type", "geom_size", "geom_pos", "geom_quat", "geom_bodyid", "geom_contype", "geom_conaffinity")
    fields += ("geom_condim", "geom_friction", "geom_solref", "geom_solimp", "geom_margin", "geom_gap", "geom_group")
    for name, g in names_a.items():
        for field in fields:
            assert np.array_equal(getattr(a, field)[g], getattr(b, field)[names_b[name]]), (name, field)


def test_visual_geoms_are_meshes_that_collide_with_nothing(spec: RobotSpec) -> None:
    a, b = build_scene(spec).model, build_visual_scene(spec).model
    added = [g for name, g in _geoms_by_name(b).items() if name not in _geoms_by_name(a)]
    assert len(added) == b.ngeom - a.ngeom > 0
    for g in added:
        assert b.geom_group[g] == VISUAL_GROUP
        assert b.geom_contype[g] == 0 and b.geom_conaffinity[g] == 0
    meshes = [g for g in added if b.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
    assert len(meshes) > 0.8 * len(added)  # a few URDF visuals are cylinders or boxes
    # Every body that weighs something is drawn.
    drawn = {int(b.geom_bodyid[g]) for g in added}
    assert {i for i in range(1, b.nbody) if b.body_mass[i] > 0.3} <= drawn
    # The physics scene has no visual geoms; both keep the collision boxes in their own group.
    assert not np.any(a.geom_group == VISUAL_GROUP)
    assert np.count_nonzero(a.geom_group == COLLISION_GROUP) == np.count_nonzero(b.geom_group == COLLISION_GROUP) > 0
    # The floor is checkered in the visual scene only.
    floor = build_visual_scene(spec).floor_geom_id
    assert b.geom_matid[floor] >= 0 and a.nmat == a.ntex == 0
    assert b.tex_type[b.mat_texid[b.geom_matid[floor], mujoco.mjtTextureRole.mjTEXROLE_RGB]] == 0  # 2D


def test_a_dae_visual_is_drawn_from_its_stl_sibling_or_left_out(tmp_path: Path) -> None:
    (tmp_path / "shin.dae").touch()
    (tmp_path / "shin.STL").touch()
    (tmp_path / "thigh.dae").touch()
    assert loadable_mesh(tmp_path / "foot.stl") == tmp_path / "foot.stl"
    sibling = loadable_mesh(tmp_path / "shin.dae")
    assert sibling is not None and sibling.name.lower() == "shin.stl"
    assert loadable_mesh(tmp_path / "thigh.dae") is None


def _standing_data(scene: Scene, q0: np.ndarray) -> mujoco.MjData:
    data = scene.make_data()
    data.qpos[:3] = q0[:3]
    data.qpos[3], data.qpos[4:7] = q0[6], q0[3:6]  # Pinocchio (x, y, z, w) -> MuJoCo (w, x, y, z)
    data.qpos[scene.qpos_adr] = q0[7:]
    mujoco.mj_forward(scene.model, data)
    return data


def test_visual_scene_steps_bit_identically_through_a_fall(spec: RobotSpec) -> None:
    physics, visual = build_scene(spec), build_visual_scene(spec)
    q0 = standing_configuration(spec, build_pinocchio_model(spec))
    runs = [(scene, _standing_data(scene, q0)) for scene in (physics, visual)]
    ncon = np.zeros((2, STEPS), dtype=int)
    body_hit_floor = False  # a collision box other than a sole's touched the floor
    for step in range(STEPS):
        for k, (scene, data) in enumerate(runs):
            q, v = data.qpos[scene.qpos_adr], data.qvel[scene.dof_adr]
            data.ctrl[scene.actuator_ids] = spec.pd_kp * (q0[7:] - q) - spec.pd_kd * v
            data.xfrc_applied[scene.torso_body_id, 0] = PUSH_N if PUSH_STEPS[0] <= step < PUSH_STEPS[1] else 0.0
            mujoco.mj_step(scene.model, data)
            ncon[k, step] = data.ncon
        (_, a), (_, b) = runs
        assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel), step
        soles = {*physics.sole_geom_ids, physics.floor_geom_id}
        body_hit_floor |= any({int(c.geom[0]), int(c.geom[1])} - soles for c in a.contact[: a.ncon])
    (_, a), (_, b) = runs
    assert np.array_equal(a.qacc, b.qacc) and np.array_equal(a.qfrc_constraint, b.qfrc_constraint)
    assert np.array_equal(ncon[0], ncon[1]) and ncon[:, 10 : PUSH_STEPS[0]].min() > 0  # stood on its soles
    assert body_hit_floor and a.qpos[2] < 0.5 * q0[2]  # and fell: the whole contact set was exercised

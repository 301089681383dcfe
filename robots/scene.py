"""Build the MuJoCo scene of a robot from the same URDF Pinocchio reads, with ``mujoco.MjSpec``.

The scene: free-floating base, a floor, one torque motor per actuated joint limited to the URDF
effort, box soles matching the spec rectangle, and collision geometry fitted to the URDF collision
meshes so that every body can hit the floor (a fall is physical). Robot geoms collide with the
floor only, never with each other. 1 ms step, implicitfast integrator, elliptic friction cones.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from robots.data_path import resolve_package_uri, robot_file
from robots.errors import InvalidConfigError
from robots.pinocchio_model import actuated_joint_names, build_pinocchio_model
from robots.spec import RobotSpec

# Robot geoms have contype ROBOT and conaffinity FLOOR; the floor the reverse. MuJoCo collides two
# geoms when (contype1 & conaffinity2) or (contype2 & conaffinity1): robot-floor only.
_ROBOT_BIT = 2
_FLOOR_BIT = 1
SOLE_THICKNESS_M = 0.01
TIMESTEP_S = 0.001


@dataclass(frozen=True)
class Scene:
    """A compiled MuJoCo model and the name maps that tie it to the robot spec."""

    spec: RobotSpec
    model: mujoco.MjModel
    joint_names: tuple[str, ...]  # actuated joints, Pinocchio's order
    qpos_adr: np.ndarray  # MuJoCo qpos address of each joint in joint_names
    dof_adr: np.ndarray  # MuJoCo qvel address of each joint in joint_names
    actuator_ids: np.ndarray  # MuJoCo actuator driving each joint in joint_names
    sole_geom_ids: tuple[int, int]  # left, right
    sole_site_ids: tuple[int, int]  # sites at the sole frames (left, right)
    floor_geom_id: int
    base_body_id: int
    torso_body_id: int

    def make_data(self) -> mujoco.MjData:
        return mujoco.MjData(self.model)


def _rpy_to_quat(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes X, Y, Z) as a MuJoCo quaternion (w, x, y, z)."""
    quat = np.zeros(4)
    mat = _rpy_to_matrix(rpy)
    mujoco.mju_mat2Quat(quat, mat.ravel())
    return quat


def _rpy_to_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _floats(text: str | None, default: str) -> tuple[float, ...]:
    return tuple(float(x) for x in (text or default).split())


@dataclass(frozen=True)
class _Collision:
    link: str
    pos: tuple[float, ...]
    rpy: tuple[float, ...]
    geometry: ET.Element


def _split_urdf(text: str) -> tuple[str, list[_Collision]]:
    """The URDF without visual/collision/gazebo elements, and its collision elements."""
    root = ET.fromstring(text)
    collisions: list[_Collision] = []
    for link in root.findall("link"):
        for element in link.findall("collision"):
            origin = element.find("origin")
            geometry = element.find("geometry")
            if geometry is not None and len(geometry):
                collisions.append(
                    _Collision(
                        link.get("name", ""),
                        _floats(origin.get("xyz") if origin is not None else None, "0 0 0"),
                        _floats(origin.get("rpy") if origin is not None else None, "0 0 0"),
                        geometry[0],
                    )
                )
            link.remove(element)
        for element in link.findall("visual"):
            link.remove(element)
    for tag in ("gazebo", "transmission"):
        for element in root.findall(tag):
            root.remove(element)
    return ET.tostring(root, encoding="unicode"), collisions


def _add_collision(spec: mujoco.MjSpec, body: mujoco.MjsBody, col: _Collision, index: int) -> None:
    tag = col.geometry.tag
    if tag not in ("mesh", "box", "cylinder", "sphere"):
        raise InvalidConfigError(f"unsupported URDF collision geometry {tag!r} on {col.link}", "urdf")
    geom = body.add_geom()
    geom.name = f"{col.link}_collision_{index}"
    geom.pos = col.pos
    geom.quat = _rpy_to_quat((col.rpy[0], col.rpy[1], col.rpy[2]))
    geom.contype, geom.conaffinity = _ROBOT_BIT, _FLOOR_BIT
    geom.group = 3
    if tag == "mesh":
        mesh = spec.add_mesh()
        mesh.name = f"{col.link}_mesh_{index}"
        mesh.file = str(resolve_package_uri(col.geometry.get("filename", "")))
        mesh.scale = _floats(col.geometry.get("scale"), "1 1 1")
        # A box fitted to the mesh's bounding box: cheap against the plane, and conservative.
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.meshname = mesh.name
    elif tag == "box":
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = np.array(_floats(col.geometry.get("size"), "0 0 0")) / 2
    elif tag == "cylinder":
        geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        geom.size = (float(col.geometry.get("radius", 0)), float(col.geometry.get("length", 0)) / 2, 0)
    else:  # sphere
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = (float(col.geometry.get("radius", 0)), 0, 0)


@lru_cache(maxsize=8)
def build_scene(spec: RobotSpec) -> Scene:
    """Compile the MuJoCo scene of ``spec`` (cached per spec: MjModel is read-only here)."""
    urdf_path = robot_file(spec.urdf)
    urdf_text, collisions = _split_urdf(urdf_path.read_text())
    mj = mujoco.MjSpec.from_string(urdf_text)
    mj.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    mj.compiler.fitaabb = True
    mj.compiler.discardvisual = False
    mj.option.timestep = TIMESTEP_S
    mj.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    mj.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC

    bodies = {b.name: b for b in mj.bodies}
    base = mj.worldbody.first_body()
    base.add_freejoint().name = "root_joint"

    floor = mj.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = (0, 0, 0.05)
    floor.contype, floor.conaffinity = _FLOOR_BIT, _ROBOT_BIT
    floor.friction = (spec.sole_friction, 0.005, 0.0001)

    foot_links = {s.parent_link for s in spec.soles}
    for index, col in enumerate(collisions):
        if col.link in foot_links or col.link not in bodies:
            continue  # the sole box replaces the foot's own collision geometry
        _add_collision(mj, bodies[col.link], col, index)

    pin_model = build_pinocchio_model(spec)
    for sole in spec.soles:
        frame = pin_model.frames[pin_model.getFrameId(sole.frame)]
        if sole.parent_link not in bodies or not pin_model.existFrame(sole.parent_link):
            raise InvalidConfigError(f"scene has no body {sole.parent_link!r}", "soles")
        # Both placements are relative to the same parent joint.
        parent = pin_model.frames[pin_model.getFrameId(sole.parent_link)]
        # Sole placement in its parent link (the URDF link frame is MuJoCo's body frame).
        local = parent.placement.inverse() * frame.placement
        rotation = local.rotation
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rotation.ravel())
        body = bodies[sole.parent_link]
        geom = body.add_geom()
        geom.name = f"{sole.side}_sole"
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = (sole.length_m / 2, sole.width_m / 2, SOLE_THICKNESS_M / 2)
        # Bottom face on the sole plane.
        geom.pos = local.translation + rotation @ np.array([0, 0, SOLE_THICKNESS_M / 2])
        geom.quat = quat
        geom.contype, geom.conaffinity = _ROBOT_BIT, _FLOOR_BIT
        geom.friction = (spec.sole_friction, 0.005, 0.0001)
        geom.condim = 3
        site = body.add_site()
        site.name = f"{sole.side}_sole"
        site.pos = local.translation
        site.quat = quat

    names = actuated_joint_names(pin_model)
    joints = {j.name: j for j in mj.joints}
    for name in names:
        if name not in joints:
            raise InvalidConfigError(f"MuJoCo scene has no joint {name!r}", "urdf")
        joints[name].armature = spec.armature_kgm2
        joints[name].damping = (spec.joint_damping_nms, 0.0, 0.0)  # linear term only
        effort = float(pin_model.effortLimit[pin_model.joints[pin_model.getJointId(name)].idx_v])
        actuator = mj.add_actuator()
        actuator.name = name
        actuator.target = name
        actuator.trntype = mujoco.mjtTrn.mjTRN_JOINT
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = (-effort, effort)

    model = mj.compile()
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]

    def _id(obj: mujoco.mjtObj, name: str) -> int:
        i = int(mujoco.mj_name2id(model, obj, name))
        if i < 0:
            raise InvalidConfigError(f"MuJoCo scene has no {obj.name} {name!r}", "urdf")
        return i

    return Scene(
        spec=spec,
        model=model,
        joint_names=names,
        qpos_adr=np.array([model.jnt_qposadr[j] for j in jid]),
        dof_adr=np.array([model.jnt_dofadr[j] for j in jid]),
        actuator_ids=np.array([_id(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]),
        sole_geom_ids=(
            _id(mujoco.mjtObj.mjOBJ_GEOM, "left_sole"),
            _id(mujoco.mjtObj.mjOBJ_GEOM, "right_sole"),
        ),
        sole_site_ids=(
            _id(mujoco.mjtObj.mjOBJ_SITE, "left_sole"),
            _id(mujoco.mjtObj.mjOBJ_SITE, "right_sole"),
        ),
        floor_geom_id=_id(mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        base_body_id=_id(mujoco.mjtObj.mjOBJ_BODY, base.name),
        torso_body_id=_id(mujoco.mjtObj.mjOBJ_BODY, spec.torso_link),
    )

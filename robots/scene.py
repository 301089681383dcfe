"""Build the MuJoCo scene of a robot from the same URDF Pinocchio reads, with ``mujoco.MjSpec``.

The scene: free-floating base, a floor, one torque motor per actuated joint limited to the URDF
effort, box soles matching the spec rectangle, and collision geometry fitted to the URDF collision
meshes so that every body can hit the floor (a fall is physical). Robot geoms collide with the
floor only, never with each other. 1 ms step, implicitfast integrator, elliptic friction cones.
Joints: the spec's armature and viscous damping (the URDF's damping replaced); the URDF's Coulomb
friction (``<dynamics friction=...>``) kept as MuJoCo's URDF import reads it, as ``frictionloss``
[N m]: Talos 1 N m on its 20 torso, arm, gripper and head joints, none on its legs; G1 none. The
controller's model has no friction (the plant's data sets and models were made with it).
:func:`build_visual_scene` adds, for rendering only, the URDF visual meshes and a checkered floor.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from robots.data_path import resolve_package_uri, robot_file
from robots.errors import InvalidConfigError
from robots.pinocchio_model import actuated_joint_names, build_pinocchio_model
from robots.spec import RobotSpec, check_spec

# Robot geoms have contype ROBOT and conaffinity FLOOR; the floor the reverse. MuJoCo collides two
# geoms when (contype1 & conaffinity2) or (contype2 & conaffinity1): robot-floor only.
_ROBOT_BIT = 2
_FLOOR_BIT = 1
SOLE_THICKNESS_M = 0.01
TIMESTEP_S = 0.001
VISUAL_GROUP = 2  # geom group of the URDF visual meshes (visual scene only)
COLLISION_GROUP = 3  # geom group of the fitted collision boxes
_DEFAULT_RGBA: tuple[float, ...] = (0.7, 0.7, 0.7, 1.0)  # a URDF visual without a colour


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
    imu_site_id: int  # the IMU's site on the base body (spec.imu_frame)
    # sensordata address of the IMU's outputs: orientation (w x y z, 4), gyro (3), accelerometer (3)
    imu_sensor_adr: tuple[int, int, int]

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
class _UrdfGeom:
    """One ``<collision>`` or ``<visual>`` element of a URDF link."""

    link: str
    pos: tuple[float, ...]
    rpy: tuple[float, ...]
    geometry: ET.Element
    rgba: tuple[float, ...] = _DEFAULT_RGBA  # visuals only


def _parse_geom(link: str, element: ET.Element, colors: dict[str, tuple[float, ...]]) -> _UrdfGeom | None:
    origin = element.find("origin")
    geometry = element.find("geometry")
    if geometry is None or not len(geometry):
        return None
    rgba: tuple[float, ...] = _DEFAULT_RGBA
    material = element.find("material")
    if material is not None:
        color = material.find("color")
        if color is not None:
            rgba = _floats(color.get("rgba"), "0.7 0.7 0.7 1")
        else:
            rgba = colors.get(material.get("name", ""), _DEFAULT_RGBA)
    return _UrdfGeom(
        link,
        _floats(origin.get("xyz") if origin is not None else None, "0 0 0"),
        _floats(origin.get("rpy") if origin is not None else None, "0 0 0"),
        geometry[0],
        rgba,
    )


def _split_urdf(text: str) -> tuple[str, list[_UrdfGeom], list[_UrdfGeom]]:
    """The URDF without visual/collision/gazebo elements, its collision and its visual elements."""
    root = ET.fromstring(text)
    colors = {
        m.get("name", ""): _floats(c.get("rgba"), "0.7 0.7 0.7 1")
        for m in root.findall("material")
        if (c := m.find("color")) is not None
    }
    collisions: list[_UrdfGeom] = []
    visuals: list[_UrdfGeom] = []
    for link in root.findall("link"):
        for kind, found in (("collision", collisions), ("visual", visuals)):
            for element in link.findall(kind):
                geom = _parse_geom(link.get("name", ""), element, colors)
                if geom is not None:
                    found.append(geom)
                link.remove(element)
    for tag in ("gazebo", "transmission"):
        for element in root.findall(tag):
            root.remove(element)
    return ET.tostring(root, encoding="unicode"), collisions, visuals


def _set_primitive(geom: mujoco.MjsGeom, element: _UrdfGeom) -> None:
    """Type and size of a URDF box, cylinder or sphere (sizes: MuJoCo's half-extents)."""
    shape = element.geometry
    if shape.tag == "box":
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = np.array(_floats(shape.get("size"), "0 0 0")) / 2
    elif shape.tag == "cylinder":
        geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        geom.size = (float(shape.get("radius", 0)), float(shape.get("length", 0)) / 2, 0)
    else:  # sphere
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = (float(shape.get("radius", 0)), 0, 0)


def _add_collision(spec: mujoco.MjSpec, body: mujoco.MjsBody, col: _UrdfGeom, index: int) -> None:
    tag = col.geometry.tag
    if tag not in ("mesh", "box", "cylinder", "sphere"):
        raise InvalidConfigError(f"unsupported URDF collision geometry {tag!r} on {col.link}", "urdf")
    geom = body.add_geom()
    geom.name = f"{col.link}_collision_{index}"
    geom.pos = col.pos
    geom.quat = _rpy_to_quat((col.rpy[0], col.rpy[1], col.rpy[2]))
    geom.contype, geom.conaffinity = _ROBOT_BIT, _FLOOR_BIT
    geom.group = COLLISION_GROUP
    if tag == "mesh":
        mesh = spec.add_mesh()
        mesh.name = f"{col.link}_mesh_{index}"
        mesh.file = str(resolve_package_uri(col.geometry.get("filename", "")))
        mesh.scale = _floats(col.geometry.get("scale"), "1 1 1")
        # A box fitted to the mesh's bounding box: cheap against the plane, and conservative.
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.meshname = mesh.name
    else:
        _set_primitive(geom, col)


def loadable_mesh(path: Path) -> Path | None:
    """``path``, or for a COLLADA file (MuJoCo reads STL, OBJ and MSH, not DAE) its STL sibling;
    None when there is none (the visual is then left out)."""
    if path.suffix.lower() != ".dae":
        return path
    for suffix in (".stl", ".STL"):
        if (sibling := path.with_suffix(suffix)).is_file():
            return sibling
    return None


def _add_visual(spec: mujoco.MjSpec, body: mujoco.MjsBody, vis: _UrdfGeom, index: int) -> None:
    """A URDF visual as a geom that is drawn and nothing else: no contact, no mass."""
    tag = vis.geometry.tag
    mesh_file = loadable_mesh(resolve_package_uri(vis.geometry.get("filename", ""))) if tag == "mesh" else None
    if tag == "mesh" and mesh_file is None:
        return  # a DAE without an STL beside it (none in Talos's and G1's URDFs)
    geom = body.add_geom()
    geom.name = f"{vis.link}_visual_{index}"
    geom.pos = vis.pos
    geom.quat = _rpy_to_quat((vis.rpy[0], vis.rpy[1], vis.rpy[2]))
    geom.contype, geom.conaffinity = 0, 0
    geom.group = VISUAL_GROUP
    geom.rgba = vis.rgba
    # The compiler takes no inertia from geoms (inertiafromgeom false): zero density only says so twice.
    geom.density = 0.0
    if tag == "mesh":
        mesh = spec.add_mesh()
        mesh.name = f"{vis.link}_visual_mesh_{index}"
        mesh.file = str(mesh_file)
        mesh.scale = _floats(vis.geometry.get("scale"), "1 1 1")
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = mesh.name
    elif tag in ("box", "cylinder", "sphere"):
        _set_primitive(geom, vis)
    else:
        raise InvalidConfigError(f"unsupported URDF visual geometry {tag!r} on {vis.link}", "urdf")


def _add_checker_floor(spec: mujoco.MjSpec, floor: mujoco.MjsGeom) -> None:
    """A 2D checker texture on the floor plane (0.5 m squares) and a sky gradient behind it."""
    texture = spec.add_texture()
    texture.name = "floor_checker"
    texture.type = mujoco.mjtTexture.mjTEXTURE_2D
    texture.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    texture.width = texture.height = 512
    texture.rgb1 = (0.82, 0.84, 0.87)
    texture.rgb2 = (0.55, 0.58, 0.63)
    material = spec.add_material()
    material.name = "floor_checker"
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture.name
    material.texuniform = True
    material.texrepeat = (1.0, 1.0)  # one texture (2 x 2 squares) per metre
    floor.material = material.name
    sky = spec.add_texture()
    sky.name = "sky"
    sky.type = mujoco.mjtTexture.mjTEXTURE_SKYBOX
    sky.builtin = mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
    sky.width = sky.height = 256
    sky.rgb1 = (0.75, 0.83, 0.92)
    sky.rgb2 = (0.25, 0.3, 0.38)


@lru_cache(maxsize=8)
def build_scene(spec: RobotSpec) -> Scene:
    """Compile the MuJoCo scene of ``spec`` (cached per spec: MjModel is read-only here)."""
    return _compile(check_spec(spec), visual=False)


@lru_cache(maxsize=2)  # 35-85 MB each (the meshes): one per robot
def build_visual_scene(spec: RobotSpec) -> Scene:
    """The scene of :func:`build_scene` plus what a camera needs, for rendering only (cached).

    The URDF visual meshes go in geom group :data:`VISUAL_GROUP` on the same bodies, with the URDF
    origin, scale and colour; they collide with nothing and weigh nothing, so bodies, joints, qpos
    layout, inertias and collision geoms are those of :func:`build_scene` and a physics qpos shows
    as is. The floor gets a checker texture. Nothing here should be simulated with: geom ids differ.
    """
    return _compile(check_spec(spec), visual=True)


IMU_SITE = "imu"
_IMU_SENSORS = ("imu_orientation", "imu_gyro", "imu_accelerometer")


def _add_imu(mj: mujoco.MjSpec, base: mujoco.MjsBody, spec: RobotSpec, pin_model: pin.Model) -> None:
    """A site at ``spec.imu_frame`` on the base body, with MuJoCo's orientation, gyro and
    accelerometer sensors on it (ideal: the noise is the sensor model's, in models/)."""
    site = base.add_site()
    site.name = IMU_SITE
    if spec.imu_frame is not None:
        if not pin_model.existFrame(spec.imu_frame):
            raise InvalidConfigError(f"robot has no frame {spec.imu_frame!r}", "imu_frame")
        frame = pin_model.frames[pin_model.getFrameId(spec.imu_frame)]
        if frame.parentJoint != 1:
            raise InvalidConfigError(f"imu_frame {spec.imu_frame!r} is not on the floating base", "imu_frame")
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(frame.placement.rotation).ravel())
        site.pos = frame.placement.translation
        site.quat = quat
    for name, kind in zip(
        _IMU_SENSORS,
        (mujoco.mjtSensor.mjSENS_FRAMEQUAT, mujoco.mjtSensor.mjSENS_GYRO, mujoco.mjtSensor.mjSENS_ACCELEROMETER),
        strict=True,
    ):
        sensor = mj.add_sensor()
        sensor.name = name
        sensor.type = kind
        sensor.objtype = mujoco.mjtObj.mjOBJ_SITE
        sensor.objname = IMU_SITE


def _compile(spec: RobotSpec, visual: bool) -> Scene:
    urdf_path = robot_file(spec.urdf)
    urdf_text, collisions, visuals = _split_urdf(urdf_path.read_text())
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

    pin_model = build_pinocchio_model(spec)
    # The sole box replaces the collision geometry of every link that moves with a sole: a
    # parent_link given as the sole's own fixed link (Talos's left_sole_link) left the ankle's box
    # 4.6 cm into the floor, and the robot stood on it, not on its sole.
    sole_joints = {pin_model.frames[pin_model.getFrameId(s.frame)].parentJoint for s in spec.soles}
    foot_links = {
        link
        for link in {col.link for col in collisions}
        if pin_model.existBodyName(link) and pin_model.frames[pin_model.getBodyId(link)].parentJoint in sole_joints
    }
    for index, col in enumerate(collisions):
        if col.link in foot_links or col.link not in bodies:
            continue
        _add_collision(mj, bodies[col.link], col, index)
    if visual:
        _add_checker_floor(mj, floor)
        for index, vis in enumerate(visuals):
            if vis.link in bodies:
                _add_visual(mj, bodies[vis.link], vis, index)

    for sole in spec.soles:
        frame = pin_model.frames[pin_model.getFrameId(sole.frame)]
        if sole.parent_link not in bodies or not pin_model.existFrame(sole.parent_link):
            raise InvalidConfigError(f"scene has no body {sole.parent_link!r}", "soles")
        # Both placements are relative to the same parent joint: a sole frame of the URDF's that
        # hangs on another joint than parent_link's put the MuJoCo sole 3 cm off Pinocchio's once
        # that joint moved (Talos's left sole given leg_left_5_link, the ankle rolled 0.3 rad).
        parent = pin_model.frames[pin_model.getFrameId(sole.parent_link)]
        if frame.parentJoint != parent.parentJoint:
            raise InvalidConfigError(
                f"sole frame {sole.frame!r} moves with joint {pin_model.names[frame.parentJoint]!r}, its parent_link "
                f"{sole.parent_link!r} with {pin_model.names[parent.parentJoint]!r}: give the link the frame is on",
                "soles",
            )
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

    _add_imu(mj, base, spec, pin_model)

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
        imu_site_id=_id(mujoco.mjtObj.mjOBJ_SITE, IMU_SITE),
        imu_sensor_adr=tuple(  # type: ignore[arg-type]
            int(model.sensor_adr[_id(mujoco.mjtObj.mjOBJ_SENSOR, name)]) for name in _IMU_SENSORS
        ),
    )

"""MP4 (or one PNG) of a scenario: MuJoCo's offscreen renderer on the CPU, the push drawn as an arrow.

The robot is drawn with its URDF visual meshes (:func:`robots.scene.build_visual_scene`), not with
the collision boxes it is simulated as; a physics qpos shows as is (same joints, same order).

Headless Linux needs a software GL context: set ``MUJOCO_GL=egl`` (Mesa's llvmpipe) or
``MUJOCO_GL=osmesa`` *before* mujoco is imported (the ``safety-monitor`` command does it when there
is no display). Frames go to ffmpeg through imageio-ffmpeg (``pip install safety-monitor[video]``).
"""

from __future__ import annotations

import copy
import os
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from robots.errors import InvalidConfigError
from robots.scene import VISUAL_GROUP, Scene, build_visual_scene
from safety_monitor.data.faults import Push

ARROW_M_PER_N = 0.004  # arrow length per newton of push [m/N]
ARROW_MAX_M = 1.2
# The camera is framed on the robot's size: the CoM height over the soles with every joint at 0.
CAMERA_DISTANCE_PER_M = 3.9  # camera distance per metre of that height (3.6 m for Talos)
LOOKAT_HEIGHT_FRACTION = 0.65  # the camera aims this fraction of that height above the floor


def _arrow(scene: mujoco.MjvScene, start: np.ndarray, force: np.ndarray) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    length = min(ARROW_M_PER_N * float(np.linalg.norm(force)), ARROW_MAX_M)
    if length < 1e-3:
        return
    direction = force / np.linalg.norm(force)
    tail = start - direction * (length + 0.05)  # the arrow points at the body, pushing it
    head = start - direction * 0.05
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9), np.array([1.0, 0.1, 0.1, 1.0])
    )
    # MuJoCo draws an arrow connector over half the from-to distance: aim twice as far.
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.025, tail, tail + 2.0 * (head - tail))
    scene.ngeom += 1


def _offscreen_advice(exc: Exception) -> InvalidConfigError:
    """The error for a failed offscreen context, naming the ``MUJOCO_GL`` that failed and the others."""
    tried = os.environ.get("MUJOCO_GL")
    others = [gl for gl in ("egl", "osmesa") if gl != tried]
    said = f"MUJOCO_GL={tried}" if tried else "MuJoCo's default (no MUJOCO_GL)"
    return InvalidConfigError(
        f"MuJoCo cannot render offscreen here with {said} ({exc}); try "
        + " or ".join(f"MUJOCO_GL={gl}" for gl in others),
        "video",
    )


def check_offscreen() -> None:
    """Refuse, before a simulation, a host where MuJoCo cannot render offscreen: a 1 x 1 renderer
    of an empty model is made and closed (the video's own comes after the run)."""
    try:
        renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 1, 1)
    except Exception as exc:
        raise _offscreen_advice(exc) from exc
    renderer.close()


class _Camera:
    """An offscreen renderer of the visual scene of ``scene``: side view, following the base."""

    def __init__(self, scene: Scene, width: int, height: int) -> None:
        visual = build_visual_scene(scene.spec)
        if visual.model.nq != scene.model.nq or visual.joint_names != scene.joint_names:
            raise InvalidConfigError("the visual scene does not match the simulated one", "video")
        self.scene = visual
        self.model = copy.deepcopy(visual.model)  # the visual model is shared (cached): settings go on a copy
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, width)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, height)
        self.model.vis.headlight.ambient[:] = (0.4, 0.4, 0.4)
        self.model.vis.headlight.diffuse[:] = (0.65, 0.65, 0.65)
        self.data = mujoco.MjData(self.model)
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 0
        self.option.geomgroup[0] = 1  # the floor
        self.option.geomgroup[VISUAL_GROUP] = 1  # the meshes; COLLISION_GROUP (the boxes) stays off
        try:
            self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as exc:
            raise _offscreen_advice(exc) from exc
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth = 90.0  # looking along +y: forward pushes go left to right
        self.camera.elevation = -12.0
        mujoco.mj_kinematics(self.model, self.data)  # at qpos0: the robot upright, legs straight
        mujoco.mj_comPos(self.model, self.data)
        soles_z = self.data.site_xpos[list(visual.sole_site_ids), 2].mean()
        height_m = float(self.data.subtree_com[visual.base_body_id][2] - soles_z)
        self.camera.distance = CAMERA_DISTANCE_PER_M * height_m
        self._lookat_height_m = LOOKAT_HEIGHT_FRACTION * height_m

    def frame(self, time_s: float, qpos: np.ndarray, pushes: Sequence[Push], body_id: int) -> np.ndarray:
        """The (height, width, 3) uint8 image of the robot at ``qpos`` (MuJoCo order), at ``time_s``."""
        model, data = self.model, self.data
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        com = data.subtree_com[self.scene.base_body_id]
        self.camera.lookat[:] = (com[0], com[1], self._lookat_height_m)
        self.renderer.update_scene(data, self.camera, self.option)
        for push in pushes:
            if push.start_s <= time_s < push.end_s:
                _arrow(self.renderer.scene, data.xipos[body_id].copy(), push.force(time_s))
        return np.ascontiguousarray(self.renderer.render())

    def close(self) -> None:
        self.renderer.close()


def write_video(
    scene: Scene,
    frames: Sequence[tuple[float, np.ndarray]],
    pushes: Sequence[Push],
    body_id: int,
    path: str | Path,
    fps: float,
    width: int = 640,
    height: int = 480,
) -> Path:
    """Render ``frames`` ((time [s], MuJoCo qpos) pairs) to an MP4 at ``path``, side view, the
    camera following the robot; returns the path. Written to a temporary name, then renamed."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise InvalidConfigError("--video needs imageio-ffmpeg: pip install 'safety-monitor[video]'", "video") from None
    if not frames:
        raise InvalidConfigError("no frames to render", "video")
    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise InvalidConfigError(f"video must be an .mp4 file, got {path.name!r}", "video")
    camera = _Camera(scene, width, height)
    tmp = path.with_name(path.name + ".part.mp4")
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(
        str(tmp), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24", quality=7, macro_block_size=16
    )
    done = False
    try:
        writer.send(None)
        for time_s, qpos in frames:
            writer.send(camera.frame(time_s, qpos, pushes, body_id))
        done = True
    finally:
        writer.close()
        camera.close()
        if not done:
            tmp.unlink(missing_ok=True)  # nothing half-written is left behind
    tmp.replace(path)
    return path


def write_still(
    scene: Scene,
    frame: tuple[float, np.ndarray],
    pushes: Sequence[Push],
    body_id: int,
    path: str | Path,
    width: int = 640,
    height: int = 480,
) -> Path:
    """Render one ``frame`` ((time [s], MuJoCo qpos) pair) as :func:`write_video` would, to a PNG at
    ``path``; returns the path."""
    from matplotlib import image

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InvalidConfigError(f"still must be a .png file, got {path.name!r}", "video")
    camera = _Camera(scene, width, height)
    try:
        pixels = camera.frame(frame[0], frame[1], pushes, body_id)
    finally:
        camera.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    image.imsave(path, pixels)
    return path

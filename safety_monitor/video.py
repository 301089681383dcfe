"""MP4 of a scenario: MuJoCo's offscreen renderer on the CPU, the push drawn as an arrow.

Headless Linux needs a software GL context: set ``MUJOCO_GL=egl`` (Mesa's llvmpipe) or
``MUJOCO_GL=osmesa`` *before* mujoco is imported (the ``safety-monitor`` command does it when there
is no display). Frames go to ffmpeg through imageio-ffmpeg (``pip install safety-monitor[video]``).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from robots.errors import InvalidConfigError
from robots.scene import Scene
from safety_monitor.faults import Push

ARROW_M_PER_N = 0.004  # arrow length per newton of push [m/N]
ARROW_MAX_M = 1.2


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
    model = copy.deepcopy(scene.model)  # the scene's model is shared (cached): colours go on a copy
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    model.vis.headlight.ambient[:] = (0.35, 0.35, 0.35)
    model.vis.headlight.diffuse[:] = (0.7, 0.7, 0.7)
    floor = scene.floor_geom_id
    for g in range(model.ngeom):  # the robot's fitted collision boxes are what it is simulated as
        model.geom_rgba[g] = (0.35, 0.4, 0.45, 1.0) if g == floor else (0.75, 0.78, 0.85, 1.0)
    for g in scene.sole_geom_ids:
        model.geom_rgba[g] = (0.2, 0.5, 0.9, 1.0)
    data = mujoco.MjData(model)
    option = mujoco.MjvOption()
    option.geomgroup[:] = 1  # the collision boxes live in group 3, hidden by default
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:
        raise InvalidConfigError(
            f"MuJoCo cannot render offscreen here ({exc}); set MUJOCO_GL=egl or MUJOCO_GL=osmesa", "video"
        ) from exc
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance = 3.6
    camera.azimuth = 90.0  # looking along +y: forward pushes go left to right
    camera.elevation = -12.0
    tmp = path.with_name(path.name + ".part.mp4")
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(
        str(tmp), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24", quality=7, macro_block_size=16
    )
    done = False
    try:
        writer.send(None)
        for time_s, qpos in frames:
            data.qpos[:] = qpos
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            com = data.subtree_com[scene.base_body_id]
            camera.lookat[:] = (com[0], com[1], 0.6)
            renderer.update_scene(data, camera, option)
            for push in pushes:
                if push.start_s <= time_s < push.end_s:
                    _arrow(renderer.scene, data.xipos[body_id].copy(), push.force(time_s))
            writer.send(np.ascontiguousarray(renderer.render()))
        done = True
    finally:
        writer.close()
        renderer.close()
        if not done:
            tmp.unlink(missing_ok=True)  # nothing half-written is left behind
    tmp.replace(path)
    return path

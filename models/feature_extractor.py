"""The fall predictor's features straight from the state: the monitor's lean per-sample path.

:func:`models.features.all_features` of a full :meth:`WholeBodyModel.update` gives the same
numbers (tested to 1e-9), but builds the whole balance picture: support polygon, margins,
capture point, per-sole CoPs as arrays. The monitor needs only the features, so this computes
them with one Pinocchio CoM pass, three frame placements and scalar arithmetic (the support
polygon as a list of float pairs, through the same hull and distance functions), into a buffer the
caller owns (no allocation of feature arrays per sample).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from models.capture_point import GRAVITY_MPS2, MIN_HEIGHT_M
from models.contact_point import contact_point
from models.features import ALL_FEATURES
from models.linalg import heading_rad
from models.support_polygon import hull_vertices, polygon_edges, signed_distance_to_edges
from models.whole_body import WholeBodyConfig
from robots.errors import InvalidConfigError
from robots.pinocchio_model import actuated_joint_names, build_pinocchio_model
from robots.spec import RobotSpec, check_spec

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class SupportCorners(NamedTuple):
    """What :meth:`FeatureExtractor.margin` needs: the support polygon's corners (x, y) [m] and the
    capture point (x, y) [m]."""

    touching: list[tuple[float, float]]
    icp: tuple[float, float]


class SoleGeometry(NamedTuple):
    """What :meth:`FeatureExtractor.contact` needs of a state's kinematics, as plain floats: each
    sole's rotation and origin in the world, the ground height and the mid-sole point [m], the CoM
    (x, y) [m], the capture point (x, y) [m] and the heading's cosine and sine; and for
    :meth:`FeatureExtractor.body`, the CoM's height [m] and velocity [m/s]."""

    rotations: tuple[list[list[float]], list[list[float]]]
    origins: tuple[list[float], list[float]]
    ground: float
    mid_com: tuple[float, float, float, float]  # mid-sole x, y, CoM x, y
    icp: tuple[float, float]
    c: float
    s: float
    com_z: float
    vcom: tuple[float, float, float]


def spec_features_read(spec: RobotSpec) -> dict[str, object]:
    """What of ``spec`` the features read, by its field: two specs equal in these give the same
    features. A sole is its frame's name, size and placement on its joint (how ``parent_link``
    and ``offset_m`` put it there does not matter)."""
    model = build_pinocchio_model(check_spec(spec))
    soles = []
    for sole in spec.soles:
        frame = model.frames[model.getFrameId(sole.frame)]
        placement = np.round(frame.placement.homogeneous, 12).tobytes()
        soles.append((sole.side, sole.frame, sole.length_m, sole.width_m, model.names[frame.parentJoint], placement))
    return {"urdf": spec.urdf, "soles": tuple(soles), "torso_link": spec.torso_link, "legs": spec.legs}


class FeatureExtractor:
    """Writes :data:`models.features.ALL_FEATURES` of a state into ``out``.

    ``capture_point_margin=False``: the last feature (the support polygon's hull and the distance
    to it, the costliest per sample) is not computed and reads NaN, for models that do not use it.
    """

    size = len(ALL_FEATURES)

    def __init__(
        self, spec: RobotSpec, config: WholeBodyConfig | None = None, capture_point_margin: bool = True
    ) -> None:
        check_spec(spec)
        if config is not None and not isinstance(config, WholeBodyConfig):
            raise InvalidConfigError(f"config must be a WholeBodyConfig, got {type(config).__name__}", "config")
        self.config = config or WholeBodyConfig()
        self.capture_point_margin = capture_point_margin
        self.model = build_pinocchio_model(spec)
        self.data = self.model.createData()
        model = self.model
        self._sole_frames = [model.getFrameId(s.frame) for s in spec.soles]
        self._torso_frame = model.getFrameId(spec.torso_link)
        # Pinocchio answers an unknown name with nframes; using that index corrupts memory.
        for name, frame in (
            (spec.torso_link, self._torso_frame),
            *zip((s.frame for s in spec.soles), self._sole_frames, strict=True),
        ):
            if frame >= len(model.frames):
                raise InvalidConfigError(
                    f"the robot model has no frame {name!r}", "torso_link" if name == spec.torso_link else "soles"
                )
        joints = [model.joints[model.getJointId(n)] for n in spec.sagittal_joints]
        self._sagittal_q = np.array([j.idx_q for j in joints])
        self._sagittal_v = np.array([j.idx_v for j in joints])
        names = actuated_joint_names(model)
        frontal = [model.joints[model.getJointId(n)] for n in spec.frontal_joints]
        self._frontal_q = np.array([j.idx_q for j in frontal])
        self._frontal_v = np.array([j.idx_v for j in frontal])
        self._tau = np.array([names.index(n) for n in (*spec.sagittal_joints, *spec.frontal_joints)])
        # Corners (x, y) of each sole in its frame, as plain floats.
        self._corners = [s.corners_local() for s in spec.soles]
        self._scratch = np.zeros(self.size)  # support_margin's row

    def extract(
        self, q: np.ndarray, v: np.ndarray, sole_wrenches: np.ndarray, tau: np.ndarray, out: np.ndarray
    ) -> np.ndarray:
        """Fill ``out`` (``size``,) with the features of (q, v, sole wrenches (2, 6), tau); returns it.

        The monitor's per-sample path checks nothing: give it what :meth:`RobotState.validate`
        passes (float arrays of this robot's sizes, finite, a unit x y z w quaternion), as the
        monitors and the data recorder do first; anything else gives an error from inside or a
        wrong number."""
        return self.margin(self.contact(self.body(q, v, tau, out), sole_wrenches, out), out)

    def support_margin(self, q: np.ndarray, v: np.ndarray, sole_wrenches: np.ndarray) -> float:
        """The capture point's signed distance to the support polygon [m] (positive inside), the
        last feature of :meth:`extract` by the same code, without the others: the torso's and
        the joints' features are not computed (the contact point's are, into a scratch row: the
        polygon's corners come out of the same pass)."""
        if not self.capture_point_margin:
            raise InvalidConfigError("this extractor was built with capture_point_margin=False", "capture_point_margin")
        scratch = self._scratch
        self.margin(self.contact(self.geometry(q, v), sole_wrenches, scratch), scratch)
        return float(scratch[-1])

    def geometry(self, q: np.ndarray, v: np.ndarray) -> SoleGeometry:
        """The kinematics :meth:`contact` and :meth:`body` read: one Pinocchio CoM pass (which
        also places the joints) and the two soles' placements."""
        model, data = self.model, self.data
        pin.centerOfMass(model, data, q, v)
        frames = self._sole_frames
        # Placements as nested float lists: element access on small numpy arrays costs more
        # than the arithmetic.
        left = pin.updateFramePlacement(model, data, frames[0])
        right = pin.updateFramePlacement(model, data, frames[1])
        rl, rr = left.rotation.tolist(), right.rotation.tolist()
        pl, pr = left.translation.tolist(), right.translation.tolist()
        cx, cy, cz = data.com[0].tolist()
        vx, vy, vz = data.vcom[0].tolist()
        mx, my, mz = 0.5 * (pl[0] + pr[0]), 0.5 * (pl[1] + pr[1]), 0.5 * (pl[2] + pr[2])
        yaw = heading_rad(data.oMi[1].rotation.tolist())  # the floating base's, as WholeBodyModel
        omega = math.sqrt(GRAVITY_MPS2 / max(cz - mz, MIN_HEIGHT_M))
        return SoleGeometry(
            (rl, rr),
            (pl, pr),
            mz,
            (mx, my, cx, cy),
            (cx + vx / omega, cy + vy / omega),
            math.cos(yaw),
            math.sin(yaw),
            cz,
            (vx, vy, vz),
        )

    def body(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, out: np.ndarray) -> SoleGeometry:
        """The first part of :meth:`extract`: every feature but the last three (the CoM, the torso,
        the joints) into ``out``; returns what :meth:`contact` needs of the kinematics."""
        g = self.geometry(q, v)
        model, data = self.model, self.data
        torso = pin.updateFramePlacement(model, data, self._torso_frame).rotation.tolist()
        wx, wy, _ = pin.getFrameVelocity(model, data, self._torso_frame, _WORLD_ALIGNED).angular.tolist()
        mx, my, cx, cy = g.mid_com
        vx, vy, vz = g.vcom
        c, s = g.c, g.s
        dx, dy = cx - mx, cy - my
        out[:10] = (
            c * dx + s * dy,
            -s * dx + c * dy,
            g.com_z - g.ground,
            c * vx + s * vy,
            -s * vx + c * vy,
            vz,
            # Torso pitch and roll in the mid-sole frame; the yaw rotation leaves the z row as is.
            math.atan2(-torso[2][0], math.hypot(torso[0][0], torso[1][0])),
            math.atan2(torso[2][1], torso[2][2]),
            -s * wx + c * wy,
            c * wx + s * wy,
        )
        out[10:16] = q[self._sagittal_q]
        out[16:22] = v[self._sagittal_v]
        out[22:26] = q[self._frontal_q]
        out[26:30] = v[self._frontal_v]
        out[30:40] = tau[self._tau]
        return g

    def contact(self, geometry: SoleGeometry, sole_wrenches: np.ndarray, out: np.ndarray) -> SupportCorners:
        """The second part of :meth:`extract`: the contact point's two features into ``out``, from
        :meth:`body`'s geometry and the sole wrenches; returns what :meth:`margin` needs."""
        g = geometry
        x, y, touching = self._contact_point(sole_wrenches.tolist(), g.rotations, g.origins, g.ground, g.mid_com)
        mx, my, _, _ = g.mid_com
        out[40] = g.c * (x - mx) + g.s * (y - my)
        out[41] = -g.s * (x - mx) + g.c * (y - my)
        return SupportCorners(touching, g.icp)

    def margin(self, corners: SupportCorners, out: np.ndarray) -> np.ndarray:
        """The last part of :meth:`extract`: the capture point's signed distance to the support
        polygon (NaN with ``capture_point_margin=False``) into ``out``; returns ``out``."""
        margin = math.nan
        if self.capture_point_margin:
            edges = polygon_edges(hull_vertices(corners.touching))
            margin = signed_distance_to_edges(edges, corners.icp[0], corners.icp[1])
        out[42] = margin
        return out

    def _contact_point(
        self,
        wrenches: list[list[float]],
        rotations: tuple[list[list[float]], list[list[float]]],
        origins: tuple[list[float], list[float]],
        ground: float,
        mid_com: tuple[float, float, float, float],
    ) -> tuple[float, float, list[tuple[float, float]]]:
        """The contact point's x and y in the world frame (see WholeBodyModel: the ZMP while the
        loaded soles are flat, else the force-weighted rotation edges), and the corners (x, y) of
        the support polygon: the loaded soles' corners on the ground, every corner when nothing is
        loaded (empty with ``capture_point_margin=False``, which does not need them)."""
        threshold = self.config.contact_force_n
        fx = fy = fz = tx = ty = 0.0
        loaded = [False, False]
        cops: list[tuple[float, float, float] | None] = [None, None]
        corners: list[list[tuple[float, float, float]]] = [[], []]
        for k in range(2):
            flx, fly, flz, tlx, tly, tlz = wrenches[k]
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotations[k]
            ox, oy, oz = origins[k]
            gx = r00 * flx + r01 * fly + r02 * flz
            gy = r10 * flx + r11 * fly + r12 * flz
            gz = r20 * flx + r21 * fly + r22 * flz
            fx, fy, fz = fx + gx, fy + gy, fz + gz
            # World torque about the origin: R t_local + o x f (x and y rows are all the ZMP needs).
            tx += r00 * tlx + r01 * tly + r02 * tlz + (oy * gz - oz * gy)
            ty += r10 * tlx + r11 * tly + r12 * tlz + (oz * gx - ox * gz)
            corners[k] = [
                (ox + r00 * x + r01 * y, oy + r10 * x + r11 * y, oz + r20 * x + r21 * y) for x, y in self._corners[k]
            ]
            if flz > threshold:
                loaded[k] = True
                px, py = -tly / flz, tlx / flz
                cops[k] = (ox + r00 * px + r01 * py, oy + r10 * px + r11 * py, oz + r20 * px + r21 * py)
        _, _, cx, cy = mid_com
        if (loaded[0] or loaded[1]) and fz > 0:
            zx, zy = (ground * fx - ty) / fz, (tx + ground * fy) / fz
        else:  # nothing loaded (or pulling): the CoM projection stands in, as in WholeBodyModel
            zx, zy = cx, cy
        normal = (wrenches[0][2], wrenches[1][2])
        contact = contact_point(loaded, normal, corners, cops, (zx, zy, ground), self.config.corner_contact_tolerance_m)
        x, y, _ = contact.point
        touching: list[tuple[float, float]] = []
        if self.capture_point_margin:
            if loaded[0] or loaded[1]:
                soles = [(c3, down) for c3, down in zip(corners, contact.on_ground, strict=True) if down]
            else:
                soles = [(c3, (True,) * len(c3)) for c3 in corners]
            touching = [(p[0], p[1]) for c3, down in soles for p, d in zip(c3, down, strict=True) if d]
        return x, y, touching

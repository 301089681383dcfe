"""Frame orientation task: the angular acceleration of one frame under a PD toward a rotation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller.config_checks import check_frame_id, check_gains
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.tasks.task import ResidualTask
from controller.whole_body_terms import WholeBodyTerms

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class OrientationTask(ResidualTask):
    """Rows  J_w dv - s = kp log3(R_ref R') - kd omega - dJ_w v  (angular, world-aligned).

    Parameters
    ----------
    frame_id : the Pinocchio frame (the torso, for standing).
    weight : cost weight of the residual s.
    kp, kd : orientation PD [1/s^2], [1/s].

    Attributes
    ----------
    rotation_ref : (3, 3) reference orientation of the frame in the world.
    """

    def __init__(self, frame_id: int, weight: float, kp: float, kd: float, name: str = "torso") -> None:
        super().__init__(name, weight)
        check_gains(f"task {name!r}", kp=kp, kd=kd)
        self.frame_id = check_frame_id(name, frame_id)
        self.kp = kp
        self.kd = kd
        self.rotation_ref = np.eye(3)

    def motion_structure(self, tree: KinematicTree) -> np.ndarray:
        return tree.moves(self.frame_id)

    def update(self, terms: WholeBodyTerms, rows: RowBlock, gradient: np.ndarray, layout: VariableLayout) -> None:
        model, data, frame = terms.model, terms.data, self.frame_id
        J = pin.getFrameJacobian(model, data, frame, _WORLD_ALIGNED)[3:]
        rotation = data.oMf[frame].rotation
        ex, ey, ez = pin.log3(self.rotation_ref @ rotation.T).tolist()
        wx, wy, wz = (J @ terms.v).tolist()  # the frame's angular velocity
        ax, ay, az = pin.getFrameAcceleration(model, data, frame, _WORLD_ALIGNED).angular.tolist()  # drift
        # kp e - kd w - drift on Python floats: the same IEEE operations as on (3,) arrays,
        # without NumPy's per-call cost.
        kp, kd = self.kp, self.kd
        target = np.array((kp * ex - kd * wx - ax, kp * ey - kd * wy - ay, kp * ez - kd * wz - az))
        rows.dv[...] = J
        rows.l[:] = target
        rows.u[:] = target

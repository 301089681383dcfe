"""6D frame task: a frame's position and orientation follow a reference (a swing foot's).

Rows  J dv - s = a_ref + kp e + kd (v_ref - v) - dJ v  with J the frame's world-aligned Jacobian
(linear rows first), e the position error and log3(R_ref R') the orientation error; the linear
drift is the classical one (the origin's acceleration at dv = 0).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller.config_checks import check_frame_id, check_gains
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.tasks.task import ResidualTask
from controller.whole_body_terms import WholeBodyTerms

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class FrameTask(ResidualTask):
    """Position and orientation of one frame under a PD with feedforward, in the world frame.

    Parameters
    ----------
    frame_id : the Pinocchio frame (a sole, for a swing foot).
    weight : cost weight of the 6 residuals.
    kp, kd : PD gains [1/s^2], [1/s] (linear and angular alike).

    Attributes
    ----------
    position_ref, velocity_ref, acceleration_ref : (3,) the origin's reference [m, m/s, m/s^2].
    rotation_ref : (3, 3) the frame's reference orientation; its angular velocity reference is 0.
    """

    n_slack = 6

    def __init__(self, frame_id: int, weight: float, kp: float, kd: float, name: str) -> None:
        super().__init__(name, weight)
        check_gains(f"task {name!r}", kp=kp, kd=kd)
        self.frame_id = check_frame_id(name, frame_id)
        self.kp = kp
        self.kd = kd
        self.position_ref = np.zeros(3)
        self.velocity_ref = np.zeros(3)
        self.acceleration_ref = np.zeros(3)
        self.rotation_ref = np.eye(3)

    def motion_structure(self, tree: KinematicTree) -> np.ndarray:
        return tree.moves(self.frame_id)

    def update(self, terms: WholeBodyTerms, rows: RowBlock, gradient: np.ndarray, layout: VariableLayout) -> None:
        model, data, frame = terms.model, terms.data, self.frame_id
        J = pin.getFrameJacobian(model, data, frame, _WORLD_ALIGNED)
        placement = data.oMf[frame]
        twist = J @ terms.v
        drift = pin.getFrameClassicalAcceleration(model, data, frame, _WORLD_ALIGNED)
        target = np.empty(6)
        target[:3] = (
            self.acceleration_ref
            + self.kp * (self.position_ref - placement.translation)
            + self.kd * (self.velocity_ref - twist[:3])
            - drift.linear
        )
        target[3:] = self.kp * pin.log3(self.rotation_ref @ placement.rotation.T) - self.kd * twist[3:] - drift.angular
        rows.dv[...] = J
        rows.l[:] = target
        rows.u[:] = target

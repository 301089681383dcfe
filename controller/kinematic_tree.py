"""Which velocity dofs can couple, read from the kinematic tree: the structural sparsity of the QP.

Tasks, contacts and constraints build their sparsity patterns from it, so a pattern is a function
of the model alone, never of a sampled state.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


class KinematicTree:
    """Support relations of a Pinocchio model's joints, per velocity dof.

    M[i, j] can be non-zero only when the joints of dofs i and j lie on one branch (one supports
    the other); a frame Jacobian's column only for a dof whose joint supports the frame. Sampling
    states instead let an entry that is zero up to rounding drop in or out of a pattern with the
    process's random state, and with it OSQP's factorisation and the last bits of a trajectory.
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.nv = model.nv
        joint_of_dof = np.zeros(model.nv, dtype=int)
        for j in range(1, model.njoints):
            joint = model.joints[j]
            joint_of_dof[joint.idx_v : joint.idx_v + joint.nv] = j
        supports = np.zeros((model.njoints, model.njoints), dtype=bool)  # [j, k]: k is j or above j
        for j in range(model.njoints):
            supports[j, list(model.supports[j])] = True
        self._joint_of_dof = joint_of_dof
        self._supports = supports
        self.on_branch: np.ndarray = (supports | supports.T)[np.ix_(joint_of_dof, joint_of_dof)]
        """(nv, nv) bool: the structural non-zeros of the joint-space inertia matrix M."""

    def moves(self, frame_id: int) -> np.ndarray:
        """(nv,) bool: the dofs whose motion moves frame ``frame_id`` (its Jacobian's columns)."""
        return self._supports[self.model.frames[frame_id].parentJoint][self._joint_of_dof]

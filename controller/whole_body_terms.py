"""The Pinocchio quantities of one state that every task, contact and constraint reads.

Computed once per tick by :meth:`WholeBodyTerms.update`, before any of them fills its rows.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


class WholeBodyTerms:
    """Dynamics and second-order kinematics of state (q, v) with dv = 0 (the drifts).

    After :meth:`update`, ``data`` holds the joint Jacobians, frame placements and the drift
    accelerations of every joint, so frame Jacobians and drifts are read from it
    (``pin.getFrameJacobian``, ``pin.getFrameAcceleration``).

    Attributes
    ----------
    q, v : the state (Pinocchio convention).
    M : (nv, nv) joint-space inertia matrix [kg, kg m, kg m^2], both triangles filled.
    h : (nv,) nonlinear effects (Coriolis, centrifugal, gravity) [N, N m].
    com, vcom : CoM position [m] and velocity [m/s] in the world frame.
    Jcom : (3, nv) CoM Jacobian.
    acom_drift : CoM acceleration at dv = 0 [m/s^2] (dJcom v).
    """

    def __init__(self, model: pin.Model, data: pin.Data | None = None) -> None:
        self.model = model
        self.data = model.createData() if data is None else data
        self._zero_a = np.zeros(model.nv)
        # Pinocchio 3's crba fills the upper triangle only; 4 fills both.
        pin.crba(model, self.data, pin.neutral(model))
        self.symmetrize = not np.array_equal(self.data.M, self.data.M.T)
        self.q = pin.neutral(model)
        self.v = np.zeros(model.nv)
        self.M = np.zeros((model.nv, model.nv))
        self.h = np.zeros(model.nv)
        self.com = np.zeros(3)
        self.vcom = np.zeros(3)
        self.Jcom = np.zeros((3, model.nv))
        self.acom_drift = np.zeros(3)

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute the terms of state (q, v)."""
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        M = data.M
        if self.symmetrize:
            M = np.triu(M)
            M += np.triu(M, 1).T
        self.q, self.v = q, v
        self.M = M
        self.h = data.nle.copy()
        self.com, self.vcom = data.com[0], data.vcom[0]
        self.Jcom = data.Jcom
        pin.centerOfMass(model, data, q, v, self._zero_a)  # 2nd-order kinematics with dv = 0: drifts
        pin.updateFramePlacements(model, data)
        self.acom_drift = data.acom[0]

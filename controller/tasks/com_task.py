"""CoM task with capture-point (DCM) feedback: the LIPM acceleration toward a clamped desired ZMP.

The capture point xi = c + c_dot / omega0 is driven to the reference with
xi_dot = -k (xi - xi_ref), i.e. a desired ZMP p = xi + k / omega0 (xi - xi_ref) clamped inside the
support box, and the horizontal CoM acceleration c_ddot = omega0^2 (c - p); the height follows a PD.
"""

from __future__ import annotations

import numpy as np

from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.tasks.task import ResidualTask
from controller.whole_body_terms import WholeBodyTerms
from models.capture_point import GRAVITY_MPS2
from robots.errors import InvalidConfigError

MIN_HEIGHT_M = 0.05  # omega0 = sqrt(g / z) stays finite for a CoM at (or under) the soles


class ComTask(ResidualTask):
    """Rows  Jcom dv - s = a_com_des - dJcom v.

    Parameters
    ----------
    weight : cost weight of the residual s.
    dcm_gain : k in xi_dot = -k (xi - xi_ref) [1/s].
    height_kp, height_kd : CoM height PD [1/s^2], [1/s].
    cmp_margin_m : how far outside the support box the desired ZMP (the centroidal moment
        pivot) may go [m].

    Attributes
    ----------
    com_ref : (3,) reference CoM [m]: (x, y) is xi_ref, z the height reference; set in place.
    support_box : (2, 2) [[x_min, y_min], [x_max, y_max]] the desired ZMP is clamped to [m].
    ground_z_m : height of the soles [m]; omega0 uses the CoM height above it.
    """

    def __init__(
        self,
        weight: float,
        dcm_gain: float,
        height_kp: float,
        height_kd: float,
        cmp_margin_m: float = 0.0,
        name: str = "com",
    ) -> None:
        super().__init__(name, weight)
        if not dcm_gain > 0:
            raise InvalidConfigError("dcm_gain must be positive", "dcm_gain")
        self.dcm_gain = dcm_gain
        self.height_kp = height_kp
        self.height_kd = height_kd
        self.cmp_margin_m = cmp_margin_m
        self.com_ref = np.zeros(3)
        self.support_box = np.zeros((2, 2))
        self.ground_z_m = 0.0

    def motion_structure(self, tree: KinematicTree) -> np.ndarray:
        return np.ones(tree.nv, dtype=bool)  # every link's mass moves the CoM

    def desired_acceleration(self, terms: WholeBodyTerms) -> np.ndarray:
        """a_com_des (3,) [m/s^2] for the CoM of ``terms``."""
        com, vcom = terms.com, terms.vcom
        height = max(float(com[2]) - self.ground_z_m, MIN_HEIGHT_M)
        omega = np.sqrt(GRAVITY_MPS2 / height)
        xi = com[:2] + vcom[:2] / omega
        zmp_des = xi + (self.dcm_gain / omega) * (xi - self.com_ref[:2])
        margin = self.cmp_margin_m
        zmp_des = np.clip(zmp_des, self.support_box[0] - margin, self.support_box[1] + margin)
        acom_des = np.empty(3)
        acom_des[:2] = omega**2 * (com[:2] - zmp_des)
        acom_des[2] = self.height_kp * (self.com_ref[2] - com[2]) - self.height_kd * vcom[2]
        return acom_des

    def update(self, terms: WholeBodyTerms, rows: RowBlock, gradient: np.ndarray, layout: VariableLayout) -> None:
        acom_des = self.desired_acceleration(terms)
        rows.A[:, layout.dv] = terms.Jcom
        rows.l[:] = acom_des - terms.acom_drift
        rows.u[:] = rows.l

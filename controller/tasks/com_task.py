"""CoM task with capture-point (DCM) feedback: the LIPM acceleration toward a clamped desired ZMP.

The capture point xi = c + c_dot / omega0 is driven to the reference with
xi_dot = -k (xi - xi_ref), i.e. a desired ZMP p = xi + k / omega0 (xi - xi_ref) clamped inside the
support box (or, given the support polygon's edges, moved to the polygon's nearest point), and the
horizontal CoM acceleration c_ddot = omega0^2 (c - p); the height follows a PD.
"""

from __future__ import annotations

import math

import numpy as np

from controller.config_checks import check_gains
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.tasks.task import ResidualTask
from controller.whole_body_terms import WholeBodyTerms
from models.capture_point import GRAVITY_MPS2
from models.support_polygon import Edge, nearest_point_in_polygon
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
    support_edges : None, or the support polygon's edges (:func:`models.support_polygon.polygon_edges`):
        the desired ZMP is then the polygon's point nearest it, not the box's clamp (the box's
        corner can lie off both soles when they are staggered or turned: seen after a lateral
        step, the capture point held over the landed sole's edge instead of coming back).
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
        check_gains(
            f"task {name!r}", dcm_gain=dcm_gain, height_kp=height_kp, height_kd=height_kd, cmp_margin_m=cmp_margin_m
        )
        if not dcm_gain > 0:
            raise InvalidConfigError("dcm_gain must be positive", "dcm_gain")
        self.dcm_gain = dcm_gain
        self.height_kp = height_kp
        self.height_kd = height_kd
        self.cmp_margin_m = cmp_margin_m
        self.com_ref = np.zeros(3)
        self.support_box = np.zeros((2, 2))
        self.support_edges: list[Edge] | None = None
        self.ground_z_m = 0.0

    def motion_structure(self, tree: KinematicTree) -> np.ndarray:
        return np.ones(tree.nv, dtype=bool)  # every link's mass moves the CoM

    def desired_acceleration(self, terms: WholeBodyTerms) -> np.ndarray:
        """a_com_des (3,) [m/s^2] for the CoM of ``terms``."""
        # On Python floats: the same IEEE operations as on (2,) arrays, without NumPy's per-call
        # cost (12 against 4 us a tick).
        cx, cy, cz = terms.com.tolist()
        vx, vy, vz = terms.vcom.tolist()
        rx, ry, rz = self.com_ref.tolist()
        (lo_x, lo_y), (hi_x, hi_y) = self.support_box.tolist()
        height = max(cz - self.ground_z_m, MIN_HEIGHT_M)
        omega = math.sqrt(GRAVITY_MPS2 / height)
        xi_x, xi_y = cx + vx / omega, cy + vy / omega
        gain = self.dcm_gain / omega
        margin = self.cmp_margin_m
        # Clamped as np.clip would: the lower bound first, then the upper.
        if self.support_edges is not None:
            zx, zy = nearest_point_in_polygon(self.support_edges, xi_x + gain * (xi_x - rx), xi_y + gain * (xi_y - ry))
        else:
            zx = min(max(xi_x + gain * (xi_x - rx), lo_x - margin), hi_x + margin)
            zy = min(max(xi_y + gain * (xi_y - ry), lo_y - margin), hi_y + margin)
        omega2 = float(np.float64(omega) ** 2)  # NumPy's power, as before (x * x can differ by an ulp)
        acom_des = np.empty(3)
        acom_des[0] = omega2 * (cx - zx)
        acom_des[1] = omega2 * (cy - zy)
        acom_des[2] = self.height_kp * (rz - cz) - self.height_kd * vz
        return acom_des

    def update(self, terms: WholeBodyTerms, rows: RowBlock, gradient: np.ndarray, layout: VariableLayout) -> None:
        acom_des = self.desired_acceleration(terms)
        rows.dv[...] = terms.Jcom
        np.subtract(acom_des, terms.acom_drift, out=rows.l)
        rows.u[:] = rows.l

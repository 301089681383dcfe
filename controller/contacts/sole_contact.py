"""A flat rectangular sole in 6D contact: its wrench variables, motion rows and wrench cone rows."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller.config_checks import check_frame_id, check_gains, check_name, check_positive
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.whole_body_terms import WholeBodyTerms
from robots.errors import InvalidConfigError

_LOCAL = pin.ReferenceFrame.LOCAL


class SoleContact:
    """A sole held on the ground, with wrench w = [f; tau] (6,) at the sole frame's origin, in
    the sole frame (LOCAL) [N, N m].

    Rows it owns:

    - motion (6 equalities): J dv + dJ v = -kd J v, J the sole's LOCAL frame Jacobian: the
      sole's acceleration cancels and its residual velocity decays at rate kd.
    - wrench (9 inequalities, constant): |fx|, |fy| <= mu fz (linearised friction pyramid),
      the CoP (-ty / fz, tx / fz) inside the sole rectangle shrunk by ``cop_margin``, and
      fz >= f_min; with ``torsion_limit`` two more, |tz| <= mu r fz (r: two thirds of the
      smaller CoP half-size).

    Its Jacobian of the current tick (``jacobian``) is what the dynamics and actuation rows map
    its wrench with.

    Parameters
    ----------
    name : unique within a formulation (the sole frame's name, by convention).
    frame_id : the Pinocchio sole frame (centre of the rectangle, z out of the foot).
    length_m, width_m : sole size along its x and y axes [m].
    friction : linearised friction coefficient mu.
    cop_margin : fraction (0, 1] of the sole half-sizes the CoP may use.
    min_normal_force_n : f_min [N].
    kd : residual velocity damping [1/s].
    torsion_limit : bound the yaw torque as well.
    """

    n_wrench = 6
    n_motion_rows = 6

    def __init__(
        self,
        name: str,
        frame_id: int,
        length_m: float,
        width_m: float,
        friction: float,
        cop_margin: float,
        min_normal_force_n: float,
        kd: float,
        torsion_limit: bool = False,
    ) -> None:
        check_name("contact", name)
        # Finite too: an infinite length or friction put -inf into the cone and CoP rows; a
        # boolean is no length (True read as 1 m), a string raised a bare TypeError.
        check_positive(
            f"contact {name!r}", length_m=length_m, width_m=width_m, friction=friction, cop_margin=cop_margin
        )
        if not 0 < cop_margin <= 1:
            raise InvalidConfigError(f"contact {name!r}: cop_margin must be in (0, 1]", "cop_margin")
        # A negative f_min lets the sole pull on the ground; NaN fails every solve.
        check_gains(f"contact {name!r}", min_normal_force_n=min_normal_force_n, kd=kd)
        if not isinstance(torsion_limit, bool | np.bool_):
            raise InvalidConfigError(f"contact {name!r}: torsion_limit must be True or False", "torsion_limit")
        self.name = name
        self.frame_id = check_frame_id(name, frame_id)
        self.kd = kd
        self.min_normal_force_n = min_normal_force_n
        hx, hy = cop_margin * length_m / 2, cop_margin * width_m / 2
        mu = friction
        self.torsion_limit = bool(torsion_limit)
        self.n_wrench_rows = 11 if torsion_limit else 9
        radius = 2.0 / 3.0 * min(hx, hy)
        self.torsion_rows = np.array([[0, 0, -mu * radius, 0, 0, 1], [0, 0, -mu * radius, 0, 0, -1]], dtype=float)
        # w = [fx, fy, fz, tx, ty, tz];  C w <= 0.
        self.wrench_cone = np.array(
            [
                [1, 0, -mu, 0, 0, 0],
                [-1, 0, -mu, 0, 0, 0],
                [0, 1, -mu, 0, 0, 0],
                [0, -1, -mu, 0, 0, 0],
                [0, 0, -hx, 0, -1, 0],  # -ty / fz <= hx
                [0, 0, -hx, 0, 1, 0],  # -ty / fz >= -hx
                [0, 0, -hy, 1, 0, 0],  # tx / fz <= hy
                [0, 0, -hy, -1, 0, 0],  # tx / fz >= -hy
            ],
            dtype=float,
        )
        self.jacobian = np.zeros((6, 0))

    def wrench_structure(self, layout: VariableLayout) -> np.ndarray:
        """(9 or 11, n) bool: the structural non-zeros of the wrench rows (constant ones)."""
        mask = np.zeros((self.n_wrench_rows, layout.n), dtype=bool)
        columns = layout.wrenches[self.name]
        mask[:8, columns] = self.wrench_cone != 0
        mask[8, columns.start + 2] = True
        if self.torsion_limit:
            mask[9:, columns] = self.torsion_rows != 0
        return mask

    def motion_structure(self, tree: KinematicTree, layout: VariableLayout) -> np.ndarray:
        """(6, n) bool: the structural non-zeros of the motion rows (the sole Jacobian's columns)."""
        mask = np.zeros((self.n_motion_rows, layout.n), dtype=bool)
        mask[:, layout.dv] = tree.moves(self.frame_id)
        return mask

    def setup(self, wrench_rows: RowBlock, layout: VariableLayout) -> None:
        """Write the constant wrench rows."""
        columns = layout.wrenches[self.name]
        wrench_rows.A[:8, columns] = self.wrench_cone
        wrench_rows.u[:8] = 0.0
        wrench_rows.A[8, columns.start + 2] = 1.0
        wrench_rows.l[8] = self.min_normal_force_n
        if self.torsion_limit:
            wrench_rows.A[9:, columns] = self.torsion_rows
            wrench_rows.u[9:] = 0.0

    def update(self, terms: WholeBodyTerms, motion_rows: RowBlock, layout: VariableLayout) -> None:
        """This tick's Jacobian and motion rows."""
        model, data = terms.model, terms.data
        J = pin.getFrameJacobian(model, data, self.frame_id, _LOCAL)
        self.jacobian = J
        drift = pin.getFrameAcceleration(model, data, self.frame_id, _LOCAL).vector
        motion_rows.dv[...] = J
        target = J @ terms.v
        target *= -self.kd
        np.subtract(target, drift, out=motion_rows.l)  # -kd J v - dJ v
        motion_rows.u[:] = motion_rows.l

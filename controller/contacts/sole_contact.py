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
      smaller CoP half-size); with ``contact_wrench_cone`` eight more, the yaw-torque faces of
      the contact wrench cone of the shrunk rectangle (below).

    The nine rows bound the forces and the CoP each on its own, so they accept wrenches that no
    set of forces at the rectangle's corners makes (the CoP at the heel corner with the yaw torque
    at its bound and the tangential force the wrong way, say). ``contact_wrench_cone`` adds what
    couples them: the wrenches that corner forces, each in the friction pyramid |fx_i|, |fy_i| <=
    mu fz_i, can make are exactly those of the nine rows with, for the half-sizes X, Y,

        -mu (X + Y) fz + |Y fx - mu tx| + |X fy - mu ty|  <=  tz  <=  mu (X + Y) fz - |Y fx + mu tx| - |X fy + mu ty|

    (Caron, Pham and Nakamura, 2015, the closed-form CWC of a rectangular sole), each absolute
    value split into its two signs: eight linear rows. With ``torsion_limit`` both bounds hold.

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
    contact_wrench_cone : bound the yaw torque by the corner forces' reach as well.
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
        contact_wrench_cone: bool = False,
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
        if not isinstance(contact_wrench_cone, bool | np.bool_):
            raise InvalidConfigError(
                f"contact {name!r}: contact_wrench_cone must be True or False", "contact_wrench_cone"
            )
        self.name = name
        self.frame_id = check_frame_id(name, frame_id)
        self.kd = kd
        self.min_normal_force_n = min_normal_force_n
        hx, hy = cop_margin * length_m / 2, cop_margin * width_m / 2
        mu = friction
        self.torsion_limit = bool(torsion_limit)
        self.contact_wrench_cone = bool(contact_wrench_cone)
        radius = 2.0 / 3.0 * min(hx, hy)
        torsion = [[0, 0, -mu * radius, 0, 0, 1], [0, 0, -mu * radius, 0, 0, -1]] if torsion_limit else []
        if contact_wrench_cone:
            # tz + s1 (Y fx + mu tx) + s2 (X fy + mu ty) <= mu (X + Y) fz, and
            # -tz + s1 (Y fx - mu tx) + s2 (X fy - mu ty) <= mu (X + Y) fz, for s1, s2 in {1, -1}.
            for up in (1, -1):
                for s1 in (1, -1):
                    for s2 in (1, -1):
                        torsion.append([s1 * hy, s2 * hx, -mu * (hx + hy), up * s1 * mu, up * s2 * mu, up])
        # Rows 9 on, each C w <= 0: the yaw-torque bounds asked for.
        self.torsion_rows = np.array(torsion, dtype=float).reshape(len(torsion), 6)
        self.n_wrench_rows = 9 + len(torsion)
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
        """(``n_wrench_rows``, n) bool: the structural non-zeros of the wrench rows (constant ones)."""
        mask = np.zeros((self.n_wrench_rows, layout.n), dtype=bool)
        columns = layout.wrenches[self.name]
        mask[:8, columns] = self.wrench_cone != 0
        mask[8, columns.start + 2] = True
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

"""The actuated rows of the equations of motion, bounded by the joints' torque limits; the
torques are read back from them after the solve."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controller.config_checks import check_name
from controller.constraints.constraint import Constraint
from controller.contacts.sole_contact import SoleContact
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.whole_body_terms import WholeBodyTerms
from robots.errors import InvalidConfigError


class ActuationLimits(Constraint):
    """Rows  -tau_max <= M[6:] dv + h[6:] - sum_k J_k[:, 6:]' w_k <= tau_max  (inequalities).

    Parameters
    ----------
    tau_max : (nv - 6,) torque limit of each actuated joint [N m].
    """

    equality = False

    def __init__(self, tau_max: np.ndarray, name: str = "actuation") -> None:
        self.name = check_name("constraint", name)
        given = np.asarray(tau_max)
        if given.dtype.kind not in "fi" or given.dtype == np.bool_:  # True read as 1 N m
            raise InvalidConfigError(f"{name}: tau_max must be torques [N m], got dtype {given.dtype}", "tau_max")
        self.tau_max = np.array(given, dtype=float)
        if self.tau_max.ndim != 1 or not (np.isfinite(self.tau_max).all() and (self.tau_max > 0).all()):
            # A negative one gave rows with lower over upper bounds (OSQP then solved stale data).
            raise InvalidConfigError(f"{name}: tau_max must be positive finite torques [N m], one per joint", "tau_max")
        self.tau_max.flags.writeable = False  # _tau_min below must stay its negative
        self._tau_min = -self.tau_max

    def n_rows(self, nv: int) -> int:
        return nv - 6

    def check_model(self, nv: int) -> None:
        # One torque broadcast to every joint was taken; five for 32 joints failed a tick later.
        if self.tau_max.shape != (nv - 6,):
            raise InvalidConfigError(
                f"{self.name}: tau_max holds {self.tau_max.size} torques, the model {nv - 6} joints", "tau_max"
            )

    def structure(self, tree: KinematicTree, layout: VariableLayout, contacts: Sequence[SoleContact]) -> np.ndarray:
        mask = np.zeros((layout.nv - 6, layout.n), dtype=bool)
        mask[:, layout.dv] = tree.on_branch[6:]
        for contact in contacts:
            # J_k[:, 6:]' row i: the whole wrench, when joint dof 6 + i moves the sole.
            mask[:, layout.wrenches[contact.name]] = tree.moves(contact.frame_id)[6:, None]
        return mask

    def update(
        self, terms: WholeBodyTerms, rows: RowBlock, layout: VariableLayout, contacts: Sequence[SoleContact]
    ) -> None:
        rows.dv[...] = terms.M[6:]
        A = rows.A
        for contact in contacts:
            np.negative(contact.jacobian[:, 6:].T, out=A[:, layout.wrenches[contact.name]])
        h = terms.h[6:]
        np.subtract(self._tau_min, h, out=rows.l)  # -tau_max - h
        np.subtract(self.tau_max, h, out=rows.u)

    def torques(self, rows: RowBlock, x: np.ndarray, terms: WholeBodyTerms) -> np.ndarray:
        """Joint torques [N m] of solution ``x``: the actuated rows' value, clipped to the limits."""
        tau = rows.A @ x + terms.h[6:]
        return np.minimum(np.maximum(tau, self._tau_min, out=tau), self.tau_max, out=tau)  # np.clip's result

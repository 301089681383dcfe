"""The floating-base rows of the equations of motion: the 6 unactuated dofs balance gravity,
inertia and the contact wrenches."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controller.constraints.constraint import Constraint
from controller.contacts.sole_contact import SoleContact
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.whole_body_terms import WholeBodyTerms


class FloatingBaseDynamics(Constraint):
    """Rows  M[:6] dv - sum_k J_k[:, :6]' w_k = -h[:6]  (equalities)."""

    equality = True

    def __init__(self, name: str = "dynamics") -> None:
        self.name = name

    def n_rows(self, nv: int) -> int:
        return 6

    def structure(self, tree: KinematicTree, layout: VariableLayout, contacts: Sequence[SoleContact]) -> np.ndarray:
        mask = np.zeros((6, layout.n), dtype=bool)
        mask[:, layout.dv] = tree.on_branch[:6]
        for contact in contacts:
            mask[:, layout.wrenches[contact.name]] = True  # the base dofs move every sole
        return mask

    def update(
        self, terms: WholeBodyTerms, rows: RowBlock, layout: VariableLayout, contacts: Sequence[SoleContact]
    ) -> None:
        rows.dv[...] = terms.M[:6]
        A = rows.A
        for contact in contacts:
            np.negative(contact.jacobian[:, :6].T, out=A[:, layout.wrenches[contact.name]])
        np.negative(terms.h[:6], out=rows.l)
        rows.u[:] = rows.l

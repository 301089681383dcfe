"""The constraint base class: rows of the QP that are neither a task nor a contact's own.

The dynamics-derived rows are the only ones: they map every contact's wrench through its
Jacobian, so they read the contacts' Jacobians of the tick (the contacts update first).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from controller.contacts.sole_contact import SoleContact
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout
from controller.whole_body_terms import WholeBodyTerms


class Constraint(ABC):
    """Rows  l <= A x <= u  (``equality``: l = u) over dv and the contact wrenches.

    Attributes
    ----------
    name : unique within a formulation.
    equality : whether every row is an equality.
    """

    name: str
    equality: bool

    @abstractmethod
    def n_rows(self, nv: int) -> int:
        """Number of rows for a model with ``nv`` velocity dofs."""

    def check_model(self, nv: int) -> None:  # noqa: B027 - most constraints fit any model
        """Refuse (:class:`~robots.errors.InvalidConfigError`) a model of ``nv`` velocity dofs
        that this constraint's own data does not fit; the formulation calls it when built."""

    @abstractmethod
    def structure(self, tree: KinematicTree, layout: VariableLayout, contacts: Sequence[SoleContact]) -> np.ndarray:
        """(n_rows, n) bool: the structural non-zeros of the rows."""

    @abstractmethod
    def update(
        self, terms: WholeBodyTerms, rows: RowBlock, layout: VariableLayout, contacts: Sequence[SoleContact]
    ) -> None:
        """Fill the rows for the state of ``terms`` and the contacts' Jacobians of this tick."""

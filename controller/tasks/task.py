"""The task base classes: a cost term of the QP, optionally with its own residual rows.

A task contributes constant Hessian diagonal entries, gradient entries each tick and, for a
:class:`ResidualTask`, equality rows J dv - s = a_des - dJ v on its own slack variables s.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from controller.config_checks import check_weight
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout, Weight
from controller.whole_body_terms import WholeBodyTerms
from robots.errors import InvalidConfigError


class Task(ABC):
    """A weighted cost term on the variables.

    Attributes
    ----------
    name : unique within a formulation.
    n_slack : slack variables the task adds, and as many rows (0: a pure cost).
    equality : whether those rows are equalities (a residual task's) or inequalities (a soft
        bound's, :class:`~controller.tasks.joint_position_limits.JointPositionLimits`).
    """

    n_slack: int = 0
    equality: bool = True

    def __init__(self, name: str, weight: float) -> None:
        if not isinstance(name, str) or not name:
            raise InvalidConfigError(f"a task's name must be a non-empty string, got {name!r}", "name")
        self.name = name
        self._weight = check_weight(name, weight)

    @property
    def weight(self) -> float:
        """The cost weight. The Hessian is built from it: change it on a formulation that holds
        the task with :meth:`~controller.formulation.Formulation.set_weight`, which rewrites both."""
        return self._weight

    @weight.setter
    def weight(self, value: float) -> None:
        raise InvalidConfigError(
            f"task {self.name!r}: its weight is in the QP's Hessian; change it with Formulation.set_weight "
            "(StandingQP.set_weight), which rewrites both",
            "weight",
        )

    def _set_weight(self, value: float) -> None:
        """For :meth:`Formulation.set_weight` only, which rewrites the Hessian too."""
        self._weight = check_weight(self.name, value)

    @abstractmethod
    def weights(self, layout: VariableLayout) -> list[Weight]:
        """The task's constant Hessian diagonal entries."""

    def structure(self, tree: KinematicTree, layout: VariableLayout) -> np.ndarray:
        """(n_slack, n) bool: the structural non-zeros of the task's rows."""
        return np.zeros((self.n_slack, layout.n), dtype=bool)

    def setup(self, rows: RowBlock, layout: VariableLayout) -> None:
        """Write the constant entries of the task's rows (``rows`` is empty for a pure cost)."""
        return None  # a pure cost has no rows

    @abstractmethod
    def update(self, terms: WholeBodyTerms, rows: RowBlock, gradient: np.ndarray, layout: VariableLayout) -> None:
        """Fill the task's rows and add its gradient entries into ``gradient`` (zeroed each tick
        before the tasks: two tasks on the same columns add up) for the state of ``terms``."""


class ResidualTask(Task):
    """A task  J dv + dJ v = a_des  relaxed by 3 slack variables s: rows J dv - s = a_des - dJ v,
    cost weight |s|^2.

    The slack keeps the Hessian diagonal and constant: the dense J'J block of a cost on J dv
    becomes a few constraint rows, which makes OSQP's KKT factorisation much sparser.
    """

    n_slack = 3

    def weights(self, layout: VariableLayout) -> list[Weight]:
        return [Weight(layout.slacks[self.name], self.weight)]

    @abstractmethod
    def motion_structure(self, tree: KinematicTree) -> np.ndarray:
        """(nv,) bool: the dofs that move the task's quantity (its Jacobian's columns)."""

    def structure(self, tree: KinematicTree, layout: VariableLayout) -> np.ndarray:
        mask = np.zeros((self.n_slack, layout.n), dtype=bool)
        mask[:, layout.dv] = self.motion_structure(tree)
        mask[:, layout.slacks[self.name]] = np.eye(self.n_slack, dtype=bool)
        return mask

    def setup(self, rows: RowBlock, layout: VariableLayout) -> None:
        rows.A[:, layout.slacks[self.name]] = -np.eye(self.n_slack)

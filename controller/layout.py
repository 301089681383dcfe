"""Where each part of the stacked QP sits: the variable columns and one component's rows.

The :class:`~controller.formulation.Formulation` works both out when it stacks its constraints,
contacts and tasks; the parts only ever see them through these two types.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


@dataclass(frozen=True)
class VariableLayout:
    """Columns of x = [dv (nv), one wrench (6) per contact, the task slack variables].

    Attributes
    ----------
    nv : number of velocity dofs (the joint accelerations dv come first).
    n : number of variables.
    wrenches : contact name -> its wrench columns, in contact order.
    slacks : task name -> its slack (residual) columns, for the tasks that have some.
    """

    nv: int
    n: int
    wrenches: dict[str, slice]
    slacks: dict[str, slice]

    @property
    def dv(self) -> slice:
        """The joint-acceleration columns [m/s^2, rad/s^2]."""
        return slice(0, self.nv)

    @staticmethod
    def stack(nv: int, wrenches: list[tuple[str, int]], slacks: list[tuple[str, int]]) -> VariableLayout:
        """dv first, then each (name, size) of ``wrenches`` and ``slacks`` in the order given."""
        offset = nv
        placed: list[dict[str, slice]] = [{}, {}]
        for group, sizes in zip(placed, (wrenches, slacks), strict=True):
            for name, size in sizes:
                group[name] = slice(offset, offset + size)
                offset += size
        return VariableLayout(nv, offset, placed[0], placed[1])


class RowBlock(NamedTuple):
    """One component's rows of l <= A x <= u: views into the stacked arrays.

    ``A`` spans every column (index it with the :class:`VariableLayout`); writes go straight into
    the QP handed to the solver. ``dv`` is ``A``'s joint-acceleration columns, the view every
    tick's Jacobian rows are written into (made once: a view costs about as much as the copy).
    """

    name: str
    rows: slice
    A: np.ndarray
    l: np.ndarray
    u: np.ndarray
    equality: bool
    dv: np.ndarray


class Weight(NamedTuple):
    """A constant Hessian diagonal entry: ``value`` on ``columns`` (1/2 value |x[columns]|^2)."""

    columns: slice
    value: float

"""Wrench regularisation: a small cost on every contact wrench, so the split between soles is unique."""

from __future__ import annotations

import numpy as np

from controller.layout import RowBlock, VariableLayout, Weight
from controller.tasks.task import Task
from controller.whole_body_terms import WholeBodyTerms


class WrenchRegularisation(Task):
    """Cost  weight |w_k|^2  on the wrench of each contact of the formulation (whichever they are)."""

    def __init__(self, weight: float, name: str = "wrench") -> None:
        super().__init__(name, weight)

    def weights(self, layout: VariableLayout) -> list[Weight]:
        return [Weight(columns, self.weight) for columns in layout.wrenches.values()]

    def update(self, terms: WholeBodyTerms, rows: RowBlock, gradient: np.ndarray, layout: VariableLayout) -> None:
        """Constant: nothing to fill per tick."""

"""Joint posture task: a cost pulling the joint accelerations toward a PD on a reference posture."""

from __future__ import annotations

import numpy as np

from controller.config_checks import check_gains
from controller.layout import RowBlock, VariableLayout, Weight
from controller.tasks.task import Task
from controller.whole_body_terms import WholeBodyTerms


class PostureTask(Task):
    """Cost  weight |dv_j - a_j|^2,  a_j = kp (q_ref_j - q_j) - kd v_j  on the actuated joints.

    Parameters
    ----------
    weight : cost weight.
    kp, kd : joint PD [1/s^2], [1/s].

    Attributes
    ----------
    q_ref : (nq,) reference configuration; only its joints (after the free flyer) are used.
    """

    def __init__(self, weight: float, kp: float, kd: float, nq: int, name: str = "posture") -> None:
        super().__init__(name, weight)
        check_gains(f"task {name!r}", kp=kp, kd=kd)
        self.kp = kp
        self.kd = kd
        self.q_ref = np.zeros(nq)

    def weights(self, layout: VariableLayout) -> list[Weight]:
        return [Weight(slice(6, layout.nv), self.weight)]

    def desired_acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """a_j (nv - 6,) [rad/s^2] of the actuated joints."""
        return self.kp * (self.q_ref[7:] - q[7:]) - self.kd * v[6:]

    def update(self, terms: WholeBodyTerms, rows: RowBlock, gradient: np.ndarray, layout: VariableLayout) -> None:
        gradient[6 : layout.nv] -= self.weight * self.desired_acceleration(terms.q, terms.v)

"""The joints' position ranges as soft bounds on their accelerations: a joint may accelerate only
as fast as still lets it stop inside its range, braking at ``max_braking_radps2``.

The bound is the viability one (Del Prete 2018, "Joint position and velocity bounds in
discrete-time acceleration/torque control of robot manipulators"): with q, v a joint's position
and velocity now, dt the control period and B the braking deceleration, an acceleration a held
for dt gives v1 = v + a dt at q1 = q + (v + v1) dt / 2, from where braking at B stops the joint
v1^2 / (2 B) further on. Keeping that stop at q_max,

    v1^2 + B dt v1 - 2 B (q_max - q - v dt / 2) = 0,   a_max = (v1 - v) / dt  (its positive root v1),

and the mirror image at q_min. A joint far from its limits gets a bound far above anything the
QP asks for; one moving toward a limit is braked just in time, so it can use its whole range at
speed (a fixed-horizon bound, which keeps q + v T + a T^2 / 2 in range, brakes from further out:
measured on Talos's stepping, it cost a lateral step its reach).

Bounds on joint accelerations alone are not always compatible with the rest of the QP: a stance
leg's joints move with the floating base (the sole is held), so bounding them bounds the base,
and with the sole's friction and CoP limits the problem can have no solution at all (seen on
Talos with hard bounds: primal infeasible in a lateral step). So each row has its own slack s,
a_min <= dv_j + s_j <= a_max, weighed by ``weight`` |s|^2: the QP stays feasible and pays for
every rad/s^2 it takes past a bound. A joint already past the point where B can stop it is asked
for B, no more. The ranges are the model's (URDF) position limits; a joint without a finite range
is left unbounded.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller.config_checks import check_positive
from controller.kinematic_tree import KinematicTree
from controller.layout import RowBlock, VariableLayout, Weight
from controller.tasks.task import Task
from controller.whole_body_terms import WholeBodyTerms
from robots.errors import InvalidConfigError

# Pinocchio's mark of an absent limit is a huge value: past this, a joint has no range.
UNBOUNDED = 1e30


class JointPositionLimits(Task):
    """Rows  a_min(q, v) <= dv[6:] + s <= a_max(q, v)  (inequalities), cost ``weight`` |s|^2.

    Parameters
    ----------
    model : the Pinocchio model (free flyer first, then one-dof joints only).
    weight : the slack's cost weight (relative to the other tasks').
    period_s : dt, the control period [s].
    max_braking_radps2 : B, the deceleration the bound brakes with [rad/s^2], the hardest it ever
        asks for.
    """

    equality = False

    def __init__(
        self,
        model: pin.Model,
        weight: float = 100.0,
        period_s: float = 0.002,
        max_braking_radps2: float = 50.0,
        name: str = "joint position limits",
    ) -> None:
        super().__init__(name, weight)
        if model.nq != model.nv + 1:
            raise InvalidConfigError("joint position limits need one-dof joints after the free flyer", "model")
        # Finite too: an infinite period or braking gave NaN bounds.
        check_positive(f"task {name!r}", period_s=period_s, max_braking_radps2=max_braking_radps2)
        self.n_slack = model.nv - 6
        self.period_s = float(period_s)
        self.max_braking_radps2 = float(max_braking_radps2)
        self.q_min = np.array(model.lowerPositionLimit[7:], dtype=float)
        self.q_max = np.array(model.upperPositionLimit[7:], dtype=float)
        self._low_set = np.isfinite(self.q_min) & (np.abs(self.q_min) < UNBOUNDED)
        self._high_set = np.isfinite(self.q_max) & (np.abs(self.q_max) < UNBOUNDED)
        both = self._low_set & self._high_set
        if np.any(self.q_min[both] > self.q_max[both]):
            raise InvalidConfigError("a joint's lower position limit is above its upper one", "lowerPositionLimit")
        # The absent limits as 0 in the arithmetic (their bound is then set to infinity).
        self._q_min = np.where(self._low_set, self.q_min, 0.0)
        self._q_max = np.where(self._high_set, self.q_max, 0.0)
        self._low_unset, self._high_unset = ~self._low_set, ~self._high_set  # per tick: no inversions

    def weights(self, layout: VariableLayout) -> list[Weight]:
        return [Weight(layout.slacks[self.name], self.weight)]

    def structure(self, tree: KinematicTree, layout: VariableLayout) -> np.ndarray:
        mask = np.zeros((self.n_slack, layout.n), dtype=bool)
        mask[:, 6 : layout.nv] = np.eye(self.n_slack, dtype=bool)
        mask[:, layout.slacks[self.name]] = np.eye(self.n_slack, dtype=bool)
        return mask

    def setup(self, rows: RowBlock, layout: VariableLayout) -> None:
        rows.A[:, 6 : layout.nv] = np.eye(self.n_slack)
        rows.A[:, layout.slacks[self.name]] = np.eye(self.n_slack)

    def bounds(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a_min, a_max) [rad/s^2] of the joints at state (q, v) (Pinocchio convention);
        a_min <= a_max always."""
        dt, brake = self.period_s, self.max_braking_radps2
        qj, vj = q[7:], v[6:]
        a_max = (self._stop_speed(self._q_max - qj - 0.5 * dt * vj) - vj) / dt
        a_min = (-self._stop_speed(qj - self._q_min + 0.5 * dt * vj) - vj) / dt
        np.maximum(a_max, -brake, out=a_max)  # past stopping in time: brake at B, no harder
        np.minimum(a_min, brake, out=a_min)
        a_max[self._high_unset] = np.inf
        a_min[self._low_unset] = -np.inf
        # Past both stopping points at once (a narrow range, a joint already beyond one end):
        # the interval would be empty; the lower bound gives way.
        np.minimum(a_min, a_max, out=a_min)
        return a_min, a_max

    def _stop_speed(self, distance: np.ndarray) -> np.ndarray:
        """The speed [rad/s] toward a limit after one period from which braking at B stops at
        the limit: the larger root of v1^2 + B dt v1 - 2 B distance = 0 (negative: move away);
        with no real root (the joint already past its stopping point), the vertex -B dt / 2,
        whose bound the caller caps at braking at B."""
        b_dt = self.max_braking_radps2 * self.period_s
        disc = np.maximum(b_dt * b_dt + 8.0 * self.max_braking_radps2 * distance, 0.0)
        return 0.5 * (np.sqrt(disc) - b_dt)

    def update(self, terms: WholeBodyTerms, rows: RowBlock, gradient: np.ndarray, layout: VariableLayout) -> None:
        rows.l[:], rows.u[:] = self.bounds(terms.q, terms.v)

"""A whole-body QP commanding a fallback, guarded: a fallen robot's failed solves back off, and a
failed solve gives gravity compensation plus joint damping (counted in ``failures``). A solve that
raises (a singular matrix, a solver's own error) is a failed one: counted, backed off and
answered with the safe command, as the loop answers its own controller's."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller.backoff import FailureBackoff
from controller.posture_pd import PosturePD
from controller.standing_qp import StandingQP

FAILURE_BACKOFF_TICKS = 50
SAFE_DAMPING_NMS = 20.0


class GuardedQP:
    """``controller`` with the loop's failure rules, for a fallback's own QP.

    The fallen test is the loop's (:class:`~controller.backoff.FailureBackoff`): the CoM under
    half its standing height, here from the measured configuration.
    """

    def __init__(self, controller: StandingQP, backoff_ticks: int = FAILURE_BACKOFF_TICKS) -> None:
        self.controller = controller
        model = controller.model
        self._com_data = model.createData()  # the fallen test's CoM, apart from the QP's data
        self._safe = PosturePD(model, np.zeros(model.nq), 0.0, SAFE_DAMPING_NMS)
        self.backoff = FailureBackoff(backoff_ticks)
        self.failures = 0
        self.last_error: str | None = None  # the last raising solve's exception, for the report

    def com_height_m(self, q: np.ndarray) -> float:
        """The CoM's height [m] at configuration q."""
        return float(pin.centerOfMass(self.controller.model, self._com_data, q)[2])

    def reset(self, q_standing: np.ndarray) -> None:
        """Forget the failure streak; the fallen test's reference is the CoM at ``q_standing``."""
        self.backoff.reset(self.com_height_m(q_standing))

    def command(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The QP's torques for (q, v), or the safe command when it fails or backs off."""
        if self.backoff.skip(lambda: self.com_height_m(q)):
            return self._safe.torques(q, v)
        try:
            out = self.controller.compute(q, v)
            solved, tau = out.solved, out.tau
        except Exception as exc:  # a fallback's solve must not take the fallback down with it
            self.last_error = f"{type(exc).__name__}: {exc}"
            solved, tau = False, None
        self.backoff.record(solved)
        if not solved or tau is None:
            self.failures += 1
            return self._safe.torques(q, v)
        return tau

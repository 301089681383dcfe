"""Constraints of the whole-body QP that belong to no task or contact: the equations of motion."""

from __future__ import annotations

from controller.constraints.actuation_limits import ActuationLimits
from controller.constraints.constraint import Constraint
from controller.constraints.floating_base_dynamics import FloatingBaseDynamics

__all__ = ["ActuationLimits", "Constraint", "FloatingBaseDynamics"]

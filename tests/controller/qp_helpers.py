"""Shared helpers of the controller tests: a reset standing QP and random states around its posture."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from controller.gains import gains_for
from controller.standing_qp import StandingQP
from robots import RobotSpec
from robots.pinocchio_model import standing_configuration


def make_qp(spec: RobotSpec) -> StandingQP:
    """A standing QP reset at the robot's standing configuration."""
    controller = StandingQP(spec, gains_for(spec.name))
    controller.reset(standing_configuration(spec, controller.model))
    return controller


def random_state(controller: StandingQP, rng: np.random.Generator, spread: float = 0.3) -> tuple[np.ndarray, ...]:
    """(q, v, dv): the reference posture moved by up to ``spread`` [rad, m] per dof, and random
    velocities [rad/s, m/s] and accelerations [rad/s^2, m/s^2]."""
    model = controller.model
    q = pin.integrate(model, controller.q_ref, spread * rng.uniform(-1, 1, model.nv))
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def along(model: pin.Model, q: np.ndarray, v: np.ndarray, dv: np.ndarray, t: float) -> np.ndarray:
    """q(t) = q (+) (v t + dv t^2 / 2): a trajectory with velocity v and acceleration dv at t = 0."""
    return pin.integrate(model, q, v * t + 0.5 * dv * t * t)


def second_difference(
    model: pin.Model,
    state: tuple[np.ndarray, np.ndarray, np.ndarray],
    value: Callable[[np.ndarray], np.ndarray],
    step_s: float = 1e-4,
) -> tuple[np.ndarray, np.ndarray]:
    """First and second time derivatives at t = 0 of ``value(q(t))`` along q(t) = q (+) (v t + dv t^2 / 2),
    by central differences with step ``step_s`` [s]."""
    q, v, dv = state
    behind, now, ahead = (value(along(model, q, v, dv, t)) for t in (-step_s, 0.0, step_s))
    return (ahead - behind) / (2 * step_s), (ahead - 2 * now + behind) / step_s**2

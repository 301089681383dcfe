"""What the robot's state means: Pinocchio whole-body model, balance quantities, features, the
floating-base state estimator and its sensors, the CoM estimator."""

from __future__ import annotations

from models.capture_point import capture_point, natural_frequency
from models.com_estimator import ComEstimator, ComEstimatorConfig
from models.sensor_readings import SensorReadings
from models.state import RobotState
from models.state_estimator import StateEstimator, StateEstimatorConfig
from models.support_polygon import SupportPolygon, convex_hull
from models.whole_body import BalanceState, WholeBodyConfig, WholeBodyModel

__all__ = [
    "BalanceState",
    "ComEstimator",
    "ComEstimatorConfig",
    "RobotState",
    "SensorReadings",
    "StateEstimator",
    "StateEstimatorConfig",
    "SupportPolygon",
    "WholeBodyConfig",
    "WholeBodyModel",
    "capture_point",
    "convex_hull",
    "natural_frequency",
]

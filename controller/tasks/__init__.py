"""Tasks of the whole-body QP: each contributes cost entries and, with slack variables, its rows."""

from __future__ import annotations

from controller.tasks.com_task import ComTask
from controller.tasks.frame_task import FrameTask
from controller.tasks.joint_position_limits import JointPositionLimits
from controller.tasks.orientation_task import OrientationTask
from controller.tasks.posture_task import PostureTask
from controller.tasks.task import ResidualTask, Task
from controller.tasks.wrench_regularisation import WrenchRegularisation

__all__ = [
    "ComTask",
    "FrameTask",
    "JointPositionLimits",
    "OrientationTask",
    "PostureTask",
    "ResidualTask",
    "Task",
    "WrenchRegularisation",
]

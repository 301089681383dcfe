"""What to do about the state: the whole-body QP formulation (tasks, contacts, constraints), the
standing controller built from it, and the control loop with plugin/fallback hooks."""

from __future__ import annotations

from controller.posture_pd import PosturePD

__all__ = ["PosturePD"]

"""What to do about the state: standing controllers and the control loop with plugin/fallback hooks."""

from __future__ import annotations

from controller.posture_pd import PosturePD

__all__ = ["PosturePD"]

"""Polar plot of a robot's measured push-recovery thresholds: force against push azimuth, one
curve per pushed link, abrupt and incipient side by side (from :mod:`safety_monitor.data.calibration`)."""

from __future__ import annotations

import math
from pathlib import Path

from robots.errors import InvalidConfigError
from safety_monitor.atomic_write import atomic_path
from safety_monitor.data.calibration import thresholds_by_link


def threshold_polar(robot: str, path: str | Path) -> Path:
    """Write the polar plot of ``robot``'s thresholds to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(fault, thresholds_by_link(robot, fault)) for fault in ("abrupt", "incipient")]
    if not any(links for _, links in panels):
        raise InvalidConfigError(f"no measured thresholds for robot {robot!r}", "robot")
    fig, axes = plt.subplots(1, 2, subplot_kw={"projection": "polar"}, figsize=(10, 4.8))
    for ax, (fault, links) in zip(axes, panels, strict=True):
        for link, grid in links.items():
            angles = [math.radians(a) for a, _ in grid] + [math.radians(grid[0][0])]
            forces = [t for _, t in grid] + [grid[0][1]]
            ax.plot(angles, forces, marker="o", ms=3, label=link)
        ax.set_theta_zero_location("N")  # forward up, the robot's left to the left
        ax.set_title(f"{robot}: {fault} threshold [N]" + (" (plateau)" if fault == "incipient" else " (0.075 s)"))
        ax.set_rlim(0, None)
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.05, 1.0), fontsize=8)
    fig.tight_layout()
    out = Path(path)
    try:  # a failed write leaves no temporary and no open figure behind
        with atomic_path(out) as tmp:
            fig.savefig(tmp, dpi=90, format="png")
    finally:
        plt.close(fig)
    return out

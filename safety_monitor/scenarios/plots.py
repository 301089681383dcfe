"""Plots of scenario runs: CoM height over time, fault windows shaded, the alarm, the fall height.

Each panel shows one push: the run without a fallback (solid) and, when given, the same push with
each fallback that engaged (dashed, a colour per fallback). The monitor's alarm is a vertical
line, the predicted fall time (alarm + predicted lead time) a triangle on the fall-height line, the
true fall a cross; a fallback's engagement a dotted line in its colour, labelled by the plugin
whose alarm engaged it when that was not the monitor (``step``'s capture-point reflex often
comes first).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robots import load_spec
from safety_monitor.scenarios.scenario import ScenarioResult

_FALLBACK_COLOURS = {"recover": "tab:green", "step": "tab:purple", "crouch": "tab:brown"}


def _panel(ax: object, title: str, plain: ScenarioResult, with_fallbacks: Sequence[ScenarioResult]) -> None:
    fall_height = load_spec(plain.robot).fall_height_m
    for push in plain.pushes:
        ax.axvspan(push.start_s, push.end_s, color="tab:orange", alpha=0.25, lw=0)  # type: ignore[attr-defined]
    ax.axhline(fall_height, color="0.4", ls=":", lw=1)  # type: ignore[attr-defined]
    # The panel's own run is labelled by its fallback (simulate --fallback plots one run with one).
    own = "no fallback" if plain.fallback == "none" else f"fallback {plain.fallback}"
    ax.plot(plain.trace["time_s"], plain.trace["com_height_m"], color="tab:blue", lw=1.5, label=own)  # type: ignore[attr-defined]
    for run in with_fallbacks:
        ax.plot(  # type: ignore[attr-defined]
            run.trace["time_s"],
            run.trace["com_height_m"],
            color=_FALLBACK_COLOURS.get(run.fallback, "tab:gray"),
            lw=1.5,
            ls="--",
            label=f"fallback {run.fallback}",
        )
    if plain.alarm_time_s is not None:
        ax.axvline(plain.alarm_time_s, color="tab:red", lw=1.2, label="alarm")  # type: ignore[attr-defined]
        if plain.predicted_lead_time_s is not None:
            ax.plot(  # type: ignore[attr-defined]
                plain.alarm_time_s + plain.predicted_lead_time_s,
                fall_height,
                marker="v",
                color="tab:red",
                ms=7,
                ls="none",
                label="predicted fall",
            )
    for run in (plain, *with_fallbacks):
        if run.fallback_time_s is not None:
            by = "" if run.alarm_source in (None, "fall-monitor") else f" by {run.alarm_source}"
            ax.axvline(  # type: ignore[attr-defined]
                run.fallback_time_s,
                color=_FALLBACK_COLOURS.get(run.fallback, "tab:gray"),
                lw=1.2,
                ls=":",
                label=f"{run.fallback} engaged{by}",
            )
    if plain.fall_time_s is not None:
        ax.plot(plain.fall_time_s, fall_height, marker="x", color="k", ms=8, mew=2, ls="none", label="fall")  # type: ignore[attr-defined]
    ax.set_title(title, fontsize=9)  # type: ignore[attr-defined]
    ax.set_xlabel("time [s]")  # type: ignore[attr-defined]
    ax.set_ylabel("CoM height [m]")  # type: ignore[attr-defined]
    ax.set_ylim(0.0, 1.05 * max(plain.trace["com_height_m"]))  # type: ignore[attr-defined]
    ax.grid(alpha=0.3)  # type: ignore[attr-defined]


def plot_runs(
    panels: Sequence[tuple[str, ScenarioResult, Sequence[ScenarioResult]]], path: str | Path, columns: int = 3
) -> Path:
    """One panel per (title, run without fallback, the runs with a fallback, empty for none);
    writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    columns = max(1, min(columns, len(panels)))
    rows = math.ceil(len(panels) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.0 * rows), squeeze=False)
    for ax, (title, plain, with_fallbacks) in zip(axes.flat, panels, strict=False):
        _panel(ax, title, plain, with_fallbacks)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    seen: dict[str, Any] = {}
    for ax in list(axes.flat)[: len(panels)]:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, h)
    ncol = min(len(seen), 2 * columns)  # rows of entries, not one row wider than the figure
    fig.legend(list(seen.values()), list(seen.keys()), loc="lower center", ncol=ncol, fontsize=8)
    legend_rows = math.ceil(len(seen) / max(ncol, 1))
    fig.tight_layout(rect=(0, min(0.4, (0.2 + 0.17 * legend_rows) / (3.0 * rows)), 1, 1))  # room for it [in]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part.png")
    try:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")  # a one-panel figure clipped its legend
        tmp.replace(path)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return path

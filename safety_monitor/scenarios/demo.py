"""``safety-monitor demo``: the shipped predictor on safe and unsafe pushes of every fault type.

Each push runs once with the monitor alone and, when the monitor alarmed, once more with each
fallback taking over on the alarm (a push that never alarmed would run identically: runs are
deterministic; a fallback that asks for its own, eager threshold, ``step``, runs on every push).
The table gives the alarm, predicted vs true lead time and the outcome without and with each
fallback; the plot shows every run's CoM height, with each fallback that engaged.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from robots import load_spec
from robots.errors import InvalidConfigError
from safety_monitor.scenarios.parallel import ScenarioJob, run_jobs
from safety_monitor.scenarios.scenario import Scenario, ScenarioResult, push_scenario

# (fault, severity = force / measured threshold at that azimuth and link, azimuth [deg], link:
# index into the robot's pushed links): a safe push and two that fall, per fault type, from every
# side.
DEMO_PUSHES: tuple[tuple[str, float, float, int], ...] = (
    ("abrupt", 0.7, 0.0, 0),
    ("abrupt", 1.2, 180.0, 0),
    ("abrupt", 1.8, 90.0, 1),
    ("incipient", 0.7, 270.0, 0),
    ("incipient", 1.2, 135.0, 2),
    ("incipient", 1.6, 0.0, 0),
    ("intermittent", 0.8, 45.0, 0),
    ("intermittent", 1.5, 225.0, 3),
)


@dataclass(frozen=True)
class DemoRow:
    severity: float
    plain: ScenarioResult
    with_fallbacks: dict[str, ScenarioResult]  # fallback name -> its run (the plain one if it never engaged)

    @property
    def with_fallback(self) -> ScenarioResult:
        """The first fallback's run."""
        return next(iter(self.with_fallbacks.values()))


def run_demo(
    model: str,
    robot: str = "talos",
    fallbacks: tuple[str, ...] = ("recover", "step"),
    seed: int = 0,
    workers: int = 2,
    state: str = "true",
) -> list[DemoRow]:
    from controller.fallbacks import FALLBACKS, fallback_asks_threshold

    # Refused before any run: a bare "step" was split into s, t, e, p, and an unknown name failed
    # only once the plain runs were done.
    if isinstance(fallbacks, str) or not isinstance(fallbacks, tuple | list) or not fallbacks:
        raise InvalidConfigError(f"fallbacks must be a non-empty tuple of names, got {fallbacks!r}", "fallbacks")
    for name in fallbacks:
        if name not in FALLBACKS:
            raise InvalidConfigError(f"unknown fallback {name!r}; use one of {', '.join(FALLBACKS)}", "fallbacks")
    spec = load_spec(robot)
    fallbacks = tuple(dict.fromkeys(fallbacks))  # a name given twice: its column once, its runs once
    links = spec.pushed_links
    scenarios = [
        push_scenario(
            robot, fault, severity, seed=seed + i, direction_deg=azimuth, body=links[link % len(links)], state=state
        )
        for i, (fault, severity, azimuth, link) in enumerate(DEMO_PUSHES)
    ]
    plain = list(run_jobs([ScenarioJob(s, model, keep_trace=True) for s in scenarios], workers))
    jobs: list[tuple[Scenario, str]] = []
    for name in fallbacks:
        eager = fallback_asks_threshold(name, spec)
        jobs += [(s, name) for s, r in zip(scenarios, plain, strict=True) if eager or r.alarm_time_s is not None]
    results = run_jobs([ScenarioJob(s, model, name, True) for s, name in jobs], workers)
    engaged = dict(zip(jobs, results, strict=True))
    return [
        DemoRow(severity, r, {name: engaged.get((s, name), r) for name in fallbacks})
        for (_, severity, _, _), s, r in zip(DEMO_PUSHES, scenarios, plain, strict=True)
    ]


def _outcome(r: ScenarioResult) -> str:
    if r.fell:
        speed = f", impact {r.impact_torso_speed_mps:.1f} m/s" if r.impact_torso_speed_mps is not None else ""
        return f"fell at {r.fall_time_s:.2f} s{speed}"
    if r.recovered:
        return "stood"
    return f"down (CoM {r.final_com_height_m:.2f} m)"


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def demo_table(rows: list[DemoRow]) -> str:
    fallbacks = tuple(rows[0].with_fallbacks) if rows else ()
    header = (
        "fault",
        "azimuth",
        "link",
        "force [N]",
        "x thr",
        "alarm after last onset [s]",
        "pred. lead [s]",
        "true lead [s]",
        "no fallback",
        *(f"fallback {name}" for name in fallbacks),
    )
    lines = [header]
    for row in rows:
        p = row.plain
        lines.append(
            (
                p.fault,
                f"{p.direction_deg:.0f}",
                p.body,
                f"{p.force_n:.0f}",
                f"{row.severity:.1f}",
                _seconds(None if p.alarm_time_s is None else p.alarm_time_s - p.pushes[-1].start_s),
                _seconds(p.predicted_lead_time_s),
                _seconds(p.true_lead_time_s),
                _outcome(p),
                *(
                    _outcome(r) if r.fallback_time_s is not None else "not triggered"
                    for r in row.with_fallbacks.values()
                ),
            )
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    text = ["  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip() for line in lines]
    text.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(text)


def plot_demo(rows: list[DemoRow], path: str | Path) -> Path:
    from safety_monitor.scenarios.plots import plot_runs

    panels = [
        (
            f"{r.plain.fault} {r.plain.force_n:.0f} N ({r.severity:.1f}x) at {r.plain.direction_deg:.0f} deg",
            r.plain,
            [run for run in r.with_fallbacks.values() if run.fallback_time_s is not None],
        )
        for r in rows
    ]
    return plot_runs(panels, path, columns=3)

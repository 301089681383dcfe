"""Scenario runs spread over local worker processes, results in job order (same table anywhere)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from controller.plugins import Tick
from robots import load_spec
from robots.errors import InvalidConfigError
from robots.numbers import is_integer
from safety_monitor.runtime.monitor import MonitorConfig
from safety_monitor.scenarios.scenario import Scenario, ScenarioResult, run_scenario
from safety_monitor.workers import worker_pool

TRIGGERS = ("policy", "monitor", "monitor+reflex", "onset")


@dataclass(frozen=True)
class ScenarioJob:
    """One run: ``scenario`` with the monitor of ``model`` and ``fallback`` (a shipped one's
    name). ``trigger``: ``policy`` (the fallback's own: on the monitor's alarm, and on the
    capture-point reflex's too where the fallback asks for it, as ``step`` does), ``monitor`` (on
    the monitor's alarm alone), ``monitor+reflex`` (on the monitor's alarm or the capture-point
    reflex's, whichever comes first:
    :class:`~safety_monitor.runtime.capture_point_reflex.CapturePointReflex`) or ``onset`` (on the
    last push's onset, no monitor: what the fallback could do with a perfect predictor)."""

    scenario: Scenario
    model: str
    fallback: str = "none"
    keep_trace: bool = False
    trigger: str = "policy"
    threshold: float | None = None  # the monitor's alarm threshold (None: the model's)

    def __post_init__(self) -> None:
        if self.trigger not in TRIGGERS:
            raise InvalidConfigError(f"trigger must be one of {', '.join(TRIGGERS)}", "trigger")


class OnsetTrigger:
    """A plugin that raises one alarm at ``time_s``: the oracle trigger."""

    name = "onset-trigger"

    def __init__(self, time_s: float) -> None:
        self.time_s = time_s
        self.fired = False

    def on_tick(self, tick: Tick) -> None:
        if not self.fired and tick.time_s + 1e-9 >= self.time_s:
            self.fired = True
            tick.raise_alarm(self.name, "push onset")


def _run(job: ScenarioJob) -> ScenarioResult:
    if job.trigger == "onset":
        onset = job.scenario.pushes(load_spec(job.scenario.robot))[-1].start_s
        result = run_scenario(job.scenario, model=None, fallback=job.fallback, plugins=(OnsetTrigger(onset),))
    else:
        config = MonitorConfig(threshold=job.threshold)
        reflex = {"policy": None, "monitor": False, "monitor+reflex": True}[job.trigger]
        result = run_scenario(
            job.scenario, model=job.model, fallback=job.fallback, monitor_config=config, reflex=reflex
        )
    if not job.keep_trace:
        result.trace.clear()
    return result


def run_jobs(jobs: Sequence[ScenarioJob], workers: int = 1) -> Iterator[ScenarioResult]:
    """Results of ``jobs`` in their order; ``workers`` > 1 spawns that many single-threaded
    processes (every run is deterministic, so the results do not depend on ``workers``)."""
    if not (is_integer(workers) and workers >= 1):  # refused on the call, not on the first result
        raise InvalidConfigError(f"workers must be a positive integer, got {workers!r}", "workers")
    return _results(jobs, int(workers))


def _results(jobs: Sequence[ScenarioJob], workers: int) -> Iterator[ScenarioResult]:
    if workers == 1 or len(jobs) <= 1:
        yield from map(_run, jobs)
        return
    with worker_pool(min(workers, len(jobs))) as pool:
        yield from pool.map(_run, jobs)

"""Scenario runs spread over local worker processes, results in job order (same table anywhere)."""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from safety_monitor.generate import single_thread_env
from safety_monitor.scenario import Scenario, ScenarioResult, run_scenario


@dataclass(frozen=True)
class ScenarioJob:
    """One run: ``scenario`` with the monitor of ``model`` and ``fallback`` (a shipped one's name)."""

    scenario: Scenario
    model: str
    fallback: str = "none"
    keep_trace: bool = False


def _run(job: ScenarioJob) -> ScenarioResult:
    result = run_scenario(job.scenario, model=job.model, fallback=job.fallback)
    if not job.keep_trace:
        result.trace.clear()
    return result


def run_jobs(jobs: Sequence[ScenarioJob], workers: int = 1) -> Iterator[ScenarioResult]:
    """Results of ``jobs`` in their order; ``workers`` > 1 spawns that many single-threaded
    processes (every run is deterministic, so the results do not depend on ``workers``)."""
    if workers <= 1 or len(jobs) <= 1:
        yield from map(_run, jobs)
        return
    with single_thread_env():
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context) as pool:
            yield from pool.map(_run, jobs)

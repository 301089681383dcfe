"""Fallbacks measured: recovery rate, impact severity and false triggers, with and without fallback.

A study draws would-fall pushes (severity above 1: the standing controller alone falls) and safe
pushes (severity below 1) of each fault type from one seed, runs each with the fall monitor and
no fallback, then with each fallback, and counts:

- recovery rate: share of the runs that fell without a fallback that are *recovered* with it
  (not fallen, no impact, standing again at the end; see :mod:`safety_monitor.scenarios.scenario`) — the
  follow-up paper's 0.97;
- impact severity: the torso's speed at the first non-foot ground contact [m/s], mean and max
  over the would-fall pushes' runs that hit the ground, with and without the fallback (a safe
  push the fallback made fall counts in ``safe_pushes_fallen``);
- false-trigger rate: share of the safe pushes on which the monitor alarmed (the fallback took
  over), and how many of those the fallback then made fall; a push whose run without a fallback
  is undecided (it ended while the robot still moved or went down) is neither would-fall nor
  safe, and is counted apart (``undecided``);
- joint limits: the furthest any joint went past its model range in a run that ends standing
  [rad] (MuJoCo's limits are soft; the standing QP has no joint-position limit, the stepping
  QP's are soft: :class:`controller.tasks.JointPositionLimits`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.fallbacks import FALLBACKS, fallback_asks_threshold, fallback_wants_reflex
from robots import RobotSpec, load_spec
from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_integer, is_number
from safety_monitor.data.protocol import FAULT_TYPES
from safety_monitor.data.states import check_state
from safety_monitor.progress import progress_bar
from safety_monitor.scenarios.parallel import TRIGGERS, ScenarioJob, run_jobs
from safety_monitor.scenarios.scenario import Scenario, ScenarioResult, push_scenario, push_threshold_n


@dataclass(frozen=True)
class FallbackStudy:
    """``count`` would-fall and ``count`` safe pushes per fault type; severities (force over the
    measured threshold) uniform in the given ranges, onsets and severities drawn from ``seed``."""

    robot: str
    model: str  # a predictor directory (e.g. safety_monitor.pretrained.pretrained_dir(robot))
    fallbacks: tuple[str, ...] = ("recover", "crouch")
    faults: tuple[str, ...] = ("abrupt", "incipient")
    count: int = 10
    seed: int = 0
    unsafe_severity: tuple[float, float] = (1.05, 1.6)
    safe_severity: tuple[float, float] = (0.3, 0.95)
    # "policy" (each fallback's own: the monitor, and the capture-point reflex too where the
    # fallback asks for it, as step does), "monitor" (its alarm alone), "monitor+reflex" (the
    # monitor or the capture-point reflex, whichever alarms first) or "onset": engage at the push
    # onset (a perfect predictor's bound)
    trigger: str = "policy"
    threshold: float | None = None  # the monitor's alarm threshold (None: the model's)
    directions: str = "sagittal"  # "omni": each push's azimuth uniform in [0, 360) deg
    state: str = "true"  # what the controller, monitor and fallback see: "true" or "estimated"

    def __post_init__(self) -> None:
        """Every field checked by name when the study is built: an unknown fallback or another
        robot's model was found only after every run without a fallback had been simulated."""
        spec = load_spec(self.robot)  # an unknown robot, named with the known ones
        check_state(self.state)
        if self.directions not in ("sagittal", "omni"):
            raise InvalidConfigError("directions must be sagittal or omni", "directions")
        for name, least in (("count", 1), ("seed", 0)):
            value = getattr(self, name)
            if not is_integer(value) or value < least:
                raise InvalidConfigError(f"{name} must be an integer of at least {least}, got {value!r}", name)
        if self.trigger not in TRIGGERS:
            raise InvalidConfigError(f"trigger must be one of {', '.join(TRIGGERS)}", "trigger")
        for name, allowed in (("faults", FAULT_TYPES), ("fallbacks", FALLBACKS)):
            names = getattr(self, name)
            if isinstance(names, str) or not isinstance(names, tuple | list) or not names:  # "step": s, t, e, p
                raise InvalidConfigError(f"{name} must be a non-empty tuple of names, got {names!r}", name)
            for item in names:
                if item not in allowed:
                    raise InvalidConfigError(f"unknown {name[:-1]} {item!r}; use {', '.join(allowed)}", name)
            if len(set(names)) != len(names):  # a second column of the same runs
                raise InvalidConfigError(f"{name} names one twice: {', '.join(names)}", name)
        for name, bounds in (("unsafe_severity", self.unsafe_severity), ("safe_severity", self.safe_severity)):
            pair = isinstance(bounds, tuple | list) and len(bounds) == 2 and all(is_number(b) for b in bounds)
            if not (pair and all(finite_float(b) is not None for b in bounds) and 0 <= bounds[0] <= bounds[1]):
                raise InvalidConfigError(f"{name} must be (low, high), finite numbers with 0 <= low <= high", name)
        if self.threshold is not None and not (is_number(self.threshold) and 0 < self.threshold < 1):
            raise InvalidConfigError(f"threshold must be in (0, 1) or None, got {self.threshold!r}", "threshold")
        from safety_monitor.runtime.predictor_files import load_predictor

        load_predictor(self.model, spec.name)  # a missing or corrupt model, another robot's: refused now

    def scenarios(self) -> list[tuple[bool, Scenario]]:
        """(would fall by design, scenario) pairs, deterministic in ``seed``, in ``faults``' order.

        The draws are made for every fault type in FAULT_TYPES' order and the asked ones kept, so
        a fault's pushes are the same whatever other faults the study has (drawn in the asked
        order, ``--fault incipient`` alone had other pushes than beside ``--fault abrupt``)."""
        rng = np.random.default_rng(self.seed)
        drawn: dict[str, list[tuple[bool, float, int, float]]] = {}
        for fault in FAULT_TYPES:
            if not set(self.faults) - set(drawn):
                break  # the faults after the last asked one would be drawn for nothing
            drawn[fault] = []
            for unsafe, (low, high) in ((True, self.unsafe_severity), (False, self.safe_severity)):
                for _ in range(self.count):
                    severity = float(rng.uniform(low, high))
                    seed = int(rng.integers(0, 2**31 - 1))
                    azimuth = float(rng.uniform(0.0, 360.0)) if self.directions == "omni" else 0.0
                    drawn[fault].append((unsafe, severity, seed, azimuth))
        return [
            (unsafe, push_scenario(self.robot, fault, severity, seed=seed, direction_deg=azimuth, state=self.state))
            for fault in self.faults
            for unsafe, severity, seed, azimuth in drawn[fault]
        ]


@dataclass(frozen=True)
class StudyRun:
    scenario: Scenario
    fallback: str
    result: ScenarioResult


def trigger_of(study: FallbackStudy, fallback: str, spec: RobotSpec) -> str:
    """What engages ``fallback`` in ``study``: ``monitor``, ``monitor+reflex`` or ``onset``
    (``policy`` resolved: ``monitor+reflex`` for a fallback that asks for the reflex)."""
    if study.trigger != "policy":
        return study.trigger
    return "monitor+reflex" if fallback_wants_reflex(fallback, spec) else "monitor"


def run_study(study: FallbackStudy, workers: int = 1, progress: bool = True) -> list[StudyRun]:
    """Every scenario with no fallback and with each of ``study.fallbacks``. A run whose
    no-fallback twin never alarmed is that twin (the fallback never engages; runs are
    deterministic), so it is not simulated again, unless the fallback asks for its own monitor
    threshold (``step``) or the trigger is not the monitor alone. With ``trigger="onset"`` every
    scenario runs with each fallback engaged at its push onset; with ``"monitor+reflex"`` on the
    first of the monitor's alarm and the capture-point reflex's (the runs without a fallback keep
    the monitor alone: their alarms are the monitor's); with ``"policy"`` each fallback on its
    own trigger (``step``'s: the reflex too). ``progress``: bars of runs on stderr."""
    scenarios = [s for _, s in study.scenarios()]
    plain_jobs = [ScenarioJob(s, study.model, threshold=study.threshold) for s in scenarios]
    with progress_bar(len(plain_jobs), "runs without fallback", "run", progress) as bar:
        plain = []
        for result in run_jobs(plain_jobs, workers):
            plain.append(result)
            bar.update()
    # A fallback that asks for its own (eager) threshold may engage where the plain run never
    # alarmed: every scenario runs with it.
    spec = load_spec(study.robot)
    own_trigger = {
        f: (study.threshold is None and fallback_asks_threshold(f, spec)) or trigger_of(study, f, spec) != "monitor"
        for f in study.fallbacks
    }
    alarmed = [
        (s, f)
        for s, r in zip(scenarios, plain, strict=True)
        for f in study.fallbacks
        if r.alarm_time_s is not None or own_trigger[f]
    ]
    jobs = [
        ScenarioJob(s, study.model, f, trigger=trigger_of(study, f, spec), threshold=study.threshold)
        for s, f in alarmed
    ]
    with progress_bar(len(jobs), "runs with fallbacks", "run", progress) as bar:
        engaged = []
        for result in run_jobs(jobs, workers):
            engaged.append(result)
            bar.update()
    by_key = dict(zip(alarmed, engaged, strict=True))
    runs = []
    for s, r in zip(scenarios, plain, strict=True):
        runs.append(StudyRun(s, "none", r))
        for f in study.fallbacks:
            runs.append(StudyRun(s, f, by_key.get((s, f), r)))
    return runs


def _speeds(results: list[ScenarioResult]) -> dict[str, float | int | None]:
    speeds = [r.impact_torso_speed_mps for r in results if r.impact_torso_speed_mps is not None]
    return {
        "impacts": len(speeds),
        "impact_torso_speed_mean_mps": float(np.mean(speeds)) if speeds else None,
        "impact_torso_speed_max_mps": float(np.max(speeds)) if speeds else None,
    }


def _alarmed_before_fall(r: ScenarioResult) -> bool:
    """An alarm between the push's onset and the fall (one before the onset is a false alarm on a
    standing robot, not a prediction; the offline metrics call it early)."""
    alarm, fall = r.alarm_time_s, r.fall_time_s
    return alarm is not None and fall is not None and r.fault_time_s - 1e-9 <= alarm < fall


def summarise_study(runs: list[StudyRun]) -> dict[str, object]:
    """The study's figures per fallback (and for ``none``), all faults together and per fault."""
    by_key: dict[tuple[Scenario, str], ScenarioResult] = {(r.scenario, r.fallback): r.result for r in runs}
    scenarios = list(dict.fromkeys(r.scenario for r in runs))
    fallbacks = list(dict.fromkeys(r.fallback for r in runs))
    out: dict[str, object] = {"scenarios": len(scenarios)}
    groups: dict[str, list[Scenario]] = {"all": scenarios}
    for s in scenarios:
        groups.setdefault(s.fault, []).append(s)
    for group, members in groups.items():
        baseline = {s: by_key[(s, "none")] for s in members}
        would_fall = [s for s in members if baseline[s].fell]
        # An undecided run is no safe push: its alarm may be a fall's, not a false trigger.
        safe = [s for s in members if not baseline[s].fell and not baseline[s].undecided]
        false_triggers = sum(1 for s in safe if baseline[s].alarm_time_s is not None)
        entry: dict[str, object] = {
            "would_fall": len(would_fall),
            "safe": len(safe),
            "undecided": len(members) - len(would_fall) - len(safe),
            "alarmed_before_fall": sum(1 for s in would_fall if _alarmed_before_fall(baseline[s])),
            "false_triggers": false_triggers,
            "false_trigger_rate": false_triggers / len(safe) if safe else None,
        }
        for fallback in fallbacks:
            results = [by_key[(s, fallback)] for s in members]
            fell = [by_key[(s, fallback)] for s in would_fall]
            kept = [by_key[(s, fallback)] for s in safe]
            recovered = sum(1 for r in fell if r.recovered)
            entry[fallback] = {
                "recovered": recovered,
                "recovery_rate": recovered / len(fell) if fell else None,
                "fell": sum(1 for r in results if r.fell),
                "undecided": sum(1 for r in results if r.undecided),
                "safe_pushes_fallen": sum(1 for r in kept if r.fell or not r.recovered),
                "engaged_on_safe": sum(1 for r in kept if r.fallback_time_s is not None),
                # The probabilities its runs' monitors alarmed at (none for onset-engaged runs).
                "alarm_thresholds": sorted({r.alarm_threshold for r in results if r.alarm_threshold is not None}),
                **_speeds([by_key[(s, fallback)] for s in would_fall]),
                # Of the runs that end standing (a fall's impact bends joints past anything).
                "joint_limit_excess_standing_max_rad": max(
                    (r.joint_limit_excess_rad for r in results if r.recovered), default=None
                ),
            }
        out[group] = entry
    return out


def study_rows(study: FallbackStudy, runs: list[StudyRun]) -> list[dict[str, object]]:
    """One record per run, in the runs' order: the push (fault, severity over the threshold at its
    azimuth and link, force [N], azimuth [deg], pushed link, seed), the fallback and what engaged
    it, and the outcome (``would_fall``: the run without a fallback fell). Times [s] from the run's
    start, None where nothing happened (``onset_s``: the first push's, ``last_onset_s``: the last
    push's; ``engaged_push``: the push the engagement answered, the last begun by then, 1 or 2,
    0 before every onset, and ``engaged_after_onset_s`` counts from its onset, from the first
    push's for 0); ``threshold``: the probability the run's monitor
    alarmed at (``ScenarioResult.alarm_threshold``; None where no monitor ran, as on ``trigger`` onset runs)."""
    spec = load_spec(study.robot)
    baseline = {id(r.scenario): r.result.fell for r in runs if r.fallback == "none"}
    rows = []
    for run in runs:
        s, r = run.scenario, run.result
        if run.fallback == "none":
            trigger = "monitor"
        elif study.trigger == "onset":
            trigger = "onset"
        else:
            trigger = trigger_of(study, run.fallback, spec)
        engaged = r.fallback_time_s
        onsets = [push.start_s for push in s.pushes(spec)]
        last_onset = onsets[-1]  # an intermittent run's second push
        # The push the engagement answered: the last one begun by then (an intermittent run engaged
        # after its first push counted from its second, about -2 s), 0 before every onset.
        answered: int | None = None
        since: float | None = None
        if engaged is not None:
            answered = sum(1 for onset in onsets if onset <= engaged + 1e-9)
            since = engaged - onsets[max(answered, 1) - 1]
        rows.append(
            {
                "robot": s.robot,
                "fault": s.fault,
                "severity": s.force_n / push_threshold_n(s.robot, s.fault, s.direction_deg, s.body),
                "force_n": s.force_n,
                "direction_deg": s.direction_deg,
                "body": r.body,
                "seed": s.seed,
                "fallback": run.fallback,
                "trigger": trigger,
                "threshold": r.alarm_threshold,
                "would_fall": baseline[id(s)],
                "fell": r.fell,
                "recovered": r.recovered,
                "onset_s": r.fault_time_s,
                "last_onset_s": last_onset,
                "alarm_s": r.alarm_time_s,
                "engaged_s": engaged,
                "engaged_by": r.alarm_source if engaged is not None else None,
                "engaged_push": answered,
                "engaged_after_onset_s": since,
                "fall_s": r.fall_time_s,
                "ground_contact_body": r.ground_contact_body,
                "impact_torso_speed_mps": r.impact_torso_speed_mps,
                "joint_limit_excess_rad": r.joint_limit_excess_rad,
            }
        )
    return rows

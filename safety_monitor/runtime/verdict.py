"""What a fall monitor reports (status, alarm, verdict), and the front end every monitor shares.

:class:`MonitorFrontEnd` is the part of a monitor the control loop sees: the latched alarm, the
status, the counted degradations and the ``on_tick`` plugin hook. :class:`FallMonitor` (in the
control thread) and :class:`ProcessMonitor` (in a worker) differ only in how a tick is served.
A :class:`Verdict` is what crosses from the worker to the loop, as a fixed block of floats.
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from controller.plugins import Tick
from models.feature_extractor import spec_features_read
from models.plausibility import PlausibilityConfig
from robots import load_spec
from robots.errors import InvalidConfigError, UnknownRobotError
from robots.numbers import finite_float, is_integer, is_number
from robots.spec import RobotSpec
from safety_monitor.runtime.predictor import INTERVALS


class MonitorStatus(enum.Enum):
    WARMING_UP = "warming_up"  # fewer samples than one window
    OK = "ok"
    ALARM = "alarm"  # latched until reset()
    DEGRADED = "degraded"  # the last input was unusable


_STATUSES = tuple(MonitorStatus)
FAULT_REASON = "critical fault"  # the classifier's alarm
CAPTURE_POINT_REASON = "critical fault: capture point"  # MonitorConfig.capture_point_rule's
# The classical rules' debounce: samples in a row over the threshold (50 ms at 40 Hz), offline
# (safety_monitor.learning.baselines) and in the monitor's capture-point rule.
RULE_DEBOUNCE = 2


@dataclass(frozen=True)
class FallAlarm:
    """A predicted fall: when, how sure, and how long is left [s]."""

    time_s: float
    probability: float
    predicted_lead_time_s: float
    interval: str  # "[0,1]", "(1,2]" or "(2,H]"
    reason: str = FAULT_REASON  # or CAPTURE_POINT_REASON, or "degraded: ..."

    @property
    def degraded(self) -> bool:
        """Whether the alarm was raised by the degraded policy, not by a prediction."""
        return self.reason.startswith("degraded")


@dataclass(frozen=True)
class MonitorConfig:
    """degraded_policy: ``hold`` keeps the last verdict on bad input, ``alarm`` raises one.
    max_gap_s: a gap longer than this between inputs restarts the window (stale data);
    ``math.inf`` turns the check off, and with it the resync of a clock set back (which takes
    stamps more than ``max_gap_s`` behind the last one).
    threshold: the alarm's probability threshold; None keeps the model's (the lowest with
    validation FPR 0, raised by any calibration set). A lower one alarms earlier and falsely more
    often: worth it only for a fallback that does no harm on a push the robot would have survived.
    alarm_fpr: instead of a threshold, the false-alarm rate such a fallback accepts (the share of
    survived pushes it is engaged on): the model's threshold at that rate, from the curve a trained
    model carries (:meth:`safety_monitor.runtime.predictor.FallPredictor.threshold_at_fpr`); a
    model without a curve is refused when the monitor is built. Not with ``threshold``.
    plausibility: the bounds past which a state is refused as no real robot's
    (:class:`models.plausibility.PlausibilityConfig`).
    spread_sample: as a loop plugin, a sample's work is spread over five control ticks instead
    of two (the reading and the gate; the body's features; the contact point; the capture
    point's margin; the classifier), for a loop whose every tick has a tight budget: the same
    features and verdicts, the alarm raised three control ticks later (3 ms at 1 kHz).
    clock_resync_inputs: after this many inputs in a row stamped more than ``max_gap_s`` before
    the last accepted one (each later than the one before), the monitor takes their clock as its
    own (a clock set back, a restarted driver) and starts its window again; the ones before are
    DEGRADED ("non-monotonic timestamp"), as are stamps less than ``max_gap_s`` behind (late
    readings, which the clock passes within ``max_gap_s``). A single stamp out of order costs one
    input; one glitched into the future (a gap, which restarts the window) costs this many more,
    not the time until the real clock catches up with it. An input stamped exactly as the one
    before it (a driver publishing a reading twice) is skipped and counted in ``repeated``, not
    degraded.
    capture_point_rule: also alarm when the capture point's margin to the support polygon's
    edge has been at most minus the model's capture-point rule threshold for 2 samples in a row
    (a positive threshold: that far outside the polygon) (the
    classical baseline, tuned on the same validation split as the classifier's threshold and
    stored with the model); the alarm's reason says which fired, the lead-time networks read the
    same window. Off by default: measured on Talos it alarms first on 255 of 281 falls with FPR 0
    (mean lead 1.19 against 1.13 s), on G1 (the model shipped 2026-12-22) it adds 6 false alarms
    in g1-omni-test's 315 safe pushes, 8 in the 1647 of G1's four independent sets
    (``benchmarks/alarm_race.py``; README, "Embedding the monitor")."""

    degraded_policy: str = "hold"
    max_gap_s: float = 0.1
    threshold: float | None = None
    alarm_fpr: float | None = None
    plausibility: PlausibilityConfig = field(default_factory=PlausibilityConfig)
    spread_sample: bool = False
    capture_point_rule: bool = False
    clock_resync_inputs: int = 3

    def __post_init__(self) -> None:
        if isinstance(self.plausibility, dict):  # from asdict(), across the process boundary
            try:
                object.__setattr__(self, "plausibility", PlausibilityConfig(**self.plausibility))
            except TypeError as exc:  # an unknown key
                raise InvalidConfigError(f"plausibility: {exc}", "plausibility") from None
        if not isinstance(self.plausibility, PlausibilityConfig):
            raise InvalidConfigError("plausibility must be a PlausibilityConfig", "plausibility")
        for name in ("threshold", "alarm_fpr", "max_gap_s"):
            value = getattr(self, name)
            number = is_number(value)
            if not (number or (value is None and name != "max_gap_s")):
                raise InvalidConfigError(f"{name} must be a number, got {type(value).__name__}", name)
            if is_integer(value) and finite_float(value) is None:  # 10**400: an OverflowError at float() below
                raise InvalidConfigError(f"{name} is past a float's range", name)
        if self.threshold is not None and not 0.0 < self.threshold < 1.0:
            raise InvalidConfigError("threshold must be in (0, 1)", "threshold")
        if self.alarm_fpr is not None and not 0.0 < self.alarm_fpr < 1.0:
            raise InvalidConfigError("alarm_fpr must be in (0, 1)", "alarm_fpr")
        if self.alarm_fpr is not None and self.threshold is not None:
            raise InvalidConfigError("give threshold or alarm_fpr, not both", "alarm_fpr")
        if self.degraded_policy not in ("hold", "alarm"):
            raise InvalidConfigError("degraded_policy must be 'hold' or 'alarm'", "degraded_policy")
        if not self.max_gap_s > 0:
            raise InvalidConfigError("max_gap_s must be positive", "max_gap_s")
        for name in ("spread_sample", "capture_point_rule"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidConfigError(f"{name} must be True or False", name)
        resync = self.clock_resync_inputs
        if not is_integer(resync) or resync < 1:
            raise InvalidConfigError("clock_resync_inputs must be an integer >= 1", "clock_resync_inputs")
        for name in ("threshold", "alarm_fpr", "max_gap_s"):  # NumPy scalars taken, Python's kept
            if getattr(self, name) is not None:
                object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "clock_resync_inputs", int(resync))


@dataclass(frozen=True)
class Verdict:
    """A monitor's answer to sample ``seq``: its status, its latched alarm (if any), how many
    inputs it has found unusable so far, and the status it reports between samples until the
    next (``settled``: DEGRADED while the sample's features failed or an internal error latches,
    as :meth:`FallMonitor.status_between_samples` says). Crosses processes as
    :data:`Verdict.SIZE` floats."""

    seq: int
    status: MonitorStatus
    alarm: FallAlarm | None
    degraded_count: int
    settled: MonitorStatus | None = None  # None: the same as status

    SIZE = 9  # seq, status, alarm kind (0 none, 1 fault, 2 degraded, 3 capture point), time, probability, lead,
    # interval, degraded, settled

    @property
    def between_samples(self) -> MonitorStatus:
        """The status until the next verdict (``settled``, or ``status`` when not given)."""
        return self.status if self.settled is None else self.settled

    def write(self, block: np.ndarray) -> None:
        """Into ``block`` (SIZE float64s)."""
        a = self.alarm
        kind = 0 if a is None else 2 if a.degraded else 3 if a.reason == CAPTURE_POINT_REASON else 1
        # The sequence number -1 first and the new one last: a reader that sees the same number
        # before and after copying the block has a whole verdict (stores become visible in
        # program order on the machines this runs on).
        block[0] = -1.0
        block[1:] = (
            _STATUSES.index(self.status),
            kind,
            a.time_s if a else math.nan,
            a.probability if a else math.nan,
            a.predicted_lead_time_s if a else math.nan,
            INTERVALS.index(a.interval) if a else -1,
            self.degraded_count,
            _STATUSES.index(self.between_samples),
        )
        block[0] = self.seq

    @classmethod
    def read(cls, block: np.ndarray) -> Verdict:
        """From ``block``, as :meth:`write` left it (a degraded alarm's reason is not carried)."""
        kind = int(block[2])
        alarm = None
        if kind:
            reason = {1: FAULT_REASON, 3: CAPTURE_POINT_REASON}.get(kind, "degraded: worker")
            alarm = FallAlarm(float(block[3]), float(block[4]), float(block[5]), INTERVALS[int(block[6])], reason)
        return cls(int(block[0]), _STATUSES[int(block[1])], alarm, int(block[7]), _STATUSES[int(block[8])])


def _stamp_problem(stamp: object) -> str | None:
    """Why a tick's timestamp cannot be read as a float (None when it can, finite or not)."""
    if not is_number(stamp):
        return f"bad field time_s: {type(stamp).__name__}, not a number"
    try:
        float(stamp)
    except OverflowError:
        return "bad field time_s: past a float's range"
    return None


def check_monitor_arguments(spec: object, config: object) -> None:
    """A monitor's robot spec and configuration, refused by name when of the wrong type (a
    robot's name for its spec, a dict for its config)."""
    if not isinstance(spec, RobotSpec):
        raise InvalidConfigError(f"spec must be a RobotSpec (robots.load_spec), got {type(spec).__name__}", "spec")
    if config is not None and not isinstance(config, MonitorConfig):
        raise InvalidConfigError(f"config must be a MonitorConfig, got {type(config).__name__}", "config")


def check_spec_for_model(spec: RobotSpec, robot: str) -> None:
    """``spec`` reads the features as the spec of ``robot`` (the model's) did when its data were
    made: a caller's spec under the model's name with other soles, legs, torso or URDF was taken,
    and the model read the features of another robot (33 of 43 off, by up to 9.4, for Talos's
    legs swapped and 0.40 m soles). Refused, naming the first field that differs."""
    try:
        trained = load_spec(robot)
    except UnknownRobotError:  # a robot of the caller's own, no longer registered: nothing to hold it to
        return
    if spec == trained:
        return
    read, trained_read = spec_features_read(spec), spec_features_read(trained)
    for name, value in read.items():
        if value != trained_read[name]:
            raise InvalidConfigError(
                f"spec.{name} is not that of the {robot!r} spec the model was trained on (robots.load_spec"
                f"({robot!r})): the features would be another robot's; train a model for this spec, "
                "registered under a name of its own",
                name,
            )


def missed_reason(skipped: int, period_s: float, time_s: float) -> str:
    """The degraded reason of a sample at ``time_s`` [s] taken after ``skipped`` grid points
    without one (counted as "missed sample": the window has a hole the model never saw)."""
    return (
        f"missed sample: {skipped} grid point(s) without a state before {time_s:.3f} s (the model samples "
        f"at {1.0 / period_s:g} Hz: feed at least twice that)"
    )


class MonitorFrontEnd:
    """The loop-facing half of a fall monitor: alarm, status, degradations, the plugin hook.

    Subclasses serve a tick in :meth:`_serve_tick`; they call :meth:`_degrade` on anything
    unusable, which never raises: it counts the reason and, with ``degraded_policy="alarm"``,
    latches an alarm.
    """

    name = "fall-monitor"

    def __init__(self, config: MonitorConfig | None) -> None:
        self.config = config or MonitorConfig()
        self.degraded = Counter[str]()
        self.alarm: FallAlarm | None = None
        self.status = MonitorStatus.WARMING_UP
        self.last_reason: str | None = None
        self.repeated = 0  # inputs skipped for repeating the last accepted timestamp
        self._behind = 0  # inputs in a row stamped before the last accepted one
        self._behind_s = math.nan  # the last of those
        self._degraded_since_sample = False  # an input degraded since the last sample was taken

    def _behind_clock(self, time_s: float, last_s: float) -> bool:
        """An input stamped ``time_s``, before the last accepted one (``last_s``): DEGRADED
        ("non-monotonic timestamp"); or, more than ``max_gap_s`` behind and the
        ``clock_resync_inputs``-th such in a row, each later than the one before, True: the caller
        takes ``time_s`` as its clock and starts its window again (counted as "clock set back"),
        without sampling this input. Stamps less than ``max_gap_s`` behind (late readings) are
        only degraded: the real clock passes the last accepted one within ``max_gap_s``. A stamp
        equal to the last one behind is skipped as repeated, the run going on."""
        if self._behind and time_s == self._behind_s:
            self.repeated += 1
            return False
        far = last_s - time_s > self.config.max_gap_s
        self._behind = self._behind + 1 if far and self._behind and time_s > self._behind_s else int(far)
        self._behind_s = time_s
        if self._behind < self.config.clock_resync_inputs:
            self._degrade("non-monotonic timestamp", time_s)
            return False
        self._behind = 0
        self._degrade(f"clock set back: {last_s - time_s:.3f} s behind the last input, the window starts again", time_s)
        return True

    def _hole_unexplained(self, skipped: int) -> bool:
        """On a sample taken after ``skipped`` grid points without one: whether that hole in the
        window is news, no degraded input since the last sample having stood for it (a refused
        state, a bad stamp: counted under their own reasons). Starts the next sample's count."""
        unexplained = skipped > 0 and not self._degraded_since_sample
        self._degraded_since_sample = False
        return unexplained

    def _degrade_missed(self, skipped: int, period_s: float, time_s: float) -> None:
        """The sample at ``time_s`` DEGRADED for the ``skipped`` grid points before it (an
        unexplained hole: :meth:`_hole_unexplained`); the next sample's count starts after it."""
        self._degrade(missed_reason(skipped, period_s, time_s), time_s)
        self._degraded_since_sample = False

    def _degrade(self, reason: str, time_s: float) -> MonitorStatus:
        self._degraded_since_sample = True
        self.degraded[reason.split(":")[0]] += 1
        self.last_reason = reason
        if self.config.degraded_policy == "alarm" and self.alarm is None:
            self.alarm = FallAlarm(time_s, math.nan, 0.0, INTERVALS[0], reason=f"degraded: {reason}")
        self.status = MonitorStatus.ALARM if self.alarm is not None else MonitorStatus.DEGRADED
        return self.status

    def _serve_tick(self, tick: Tick) -> None:
        raise NotImplementedError

    def on_tick(self, tick: Tick) -> None:
        """Plugin hook: serve the tick, annotate it with the status, raise a new alarm."""
        had_alarm = self.alarm is not None
        stamp = tick.time_s
        if type(stamp) is not float and (reason := _stamp_problem(stamp)) is not None:
            # No number, or an integer past a float's range: every later check would raise.
            self._degrade(reason, math.nan)
        else:
            self._serve_tick(tick)
        tick.annotate("fall_monitor_status", self.status.value)
        if self.alarm is not None and not had_alarm:
            a = self.alarm
            tick.raise_alarm(
                self.name, a.reason, probability=a.probability, predicted_lead_time_s=a.predicted_lead_time_s
            )

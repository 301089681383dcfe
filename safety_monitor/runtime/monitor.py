"""The online fall monitor: the trained pipeline on a live state stream, as a loop plugin or alone.

Feed it the robot state and a timestamp at any rate (1 kHz in our loop). It samples the features
at the model's rate (40 Hz) into preallocated window buffers, runs the critical fault classifier
on every full window and, on the first window over the threshold, the lead-time classifier and
regressor, and latches an alarm until :meth:`FallMonitor.reset`. Bad input never raises: the
monitor turns DEGRADED, counts the reason, and either holds its last verdict or alarms
(``MonitorConfig.degraded_policy``).

:meth:`FallMonitor.update` does all of a sample's work at once. As a loop plugin (``on_tick``) the
work is spread: the sampling tick computes the features, the next tick runs the classifier on the
window (the alarm keeps the sample's time; it is raised one control tick later). No tick then
carries both. With ``MonitorConfig(spread_sample=True)`` it is spread over five ticks: the
sampling tick reads, checks and copies the state, the next three compute its features (the
body's, the contact point, the capture point's margin), the fifth classifies; the alarm comes four
control ticks after its sample, the features and verdicts are the same.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from controller.plugins import Tick
from models.feature_extractor import FeatureExtractor, SoleGeometry, SupportCorners
from models.features import ALL_FEATURES, FEATURE_SETS
from models.plausibility import StateBounds, floating_point_field
from models.state import RobotState
from robots.errors import InvalidConfigError, SafetyMonitorError
from robots.numbers import is_number
from robots.spec import RobotSpec
from safety_monitor.runtime.numpy_cnn import NumpyCnn
from safety_monitor.runtime.predictor import INTERVALS, FallPredictor
from safety_monitor.runtime.predictor_checks import check_predictor
from safety_monitor.runtime.predictor_files import PredictorFileError, load_predictor
from safety_monitor.runtime.verdict import (
    CAPTURE_POINT_REASON,
    FAULT_REASON,
    RULE_DEBOUNCE,
    FallAlarm,
    MonitorConfig,
    MonitorFrontEnd,
    MonitorStatus,
    check_monitor_arguments,
    check_spec_for_model,
)

__all__ = ["FallAlarm", "FallMonitor", "HeldStateWatch", "MonitorConfig", "MonitorStatus", "SampleGrid"]

_FLOAT32_MAX = float(np.finfo(np.float32).max)
_MARGIN = ALL_FEATURES.index("capture_point_margin_m")  # in the extractor's vector


class SampleGrid:
    """The sampling grid: a state is sampled at the first time at or after each grid point.
    Jitter within one period keeps the grid (as recorded offline); a whole missed slot restarts
    it at the late sample rather than catching up with a burst of close samples, and is counted
    in ``missed`` (grid points without a sample: a window with a hole in it). Inputs at about the
    grid's own rate miss slots when their stamps jitter (one a little early waits for the next):
    feed at least twice the rate. Both monitors degrade the sample that comes after a miss
    (:func:`~safety_monitor.runtime.verdict.missed_reason`) unless a degraded input stood for the
    points missed: a stream slower than the grid was classified OK, its windows'
    samples two or three periods apart where the model was trained on one."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.next_s: float | None = None
        self.missed = 0

    def due(self, time_s: float) -> bool:
        return self.next_s is None or time_s + 1e-9 >= self.next_s

    def take(self, time_s: float) -> int:
        """A sample was taken at ``time_s``: move to the next grid point. Returns how many grid
        points before it had no sample (0 on the grid)."""
        period, next_s = self.period_s, self.next_s
        # 1 ns as due() allows: a sample a whole period late to the rounding missed a point (a
        # 20 Hz stream's 50 ms steps read 0.0249999 late and kept the grid, a point without one).
        if next_s is None or time_s - next_s + 1e-9 >= period:
            skipped = 0 if next_s is None else int((time_s - next_s + 1e-9) // period)
            self.missed += skipped
            self.next_s = time_s + period
            return skipped
        self.next_s = next_s + period
        return 0

    def restart(self) -> None:
        self.next_s = None


def held_mark(state: object) -> bool:
    """Whether ``state`` is marked held (:attr:`models.state.RobotState.held`, a dict's
    ``"held"``): NumPy's True too; anything that is no truth value (an array) is no mark."""
    mark: object = False
    if isinstance(state, RobotState):
        mark = state.held
    elif isinstance(state, Mapping):
        mark = state.get("held", False)
    try:
        return bool(mark)
    except Exception:
        return False


class RefusedStateWatch:
    """Due states refused in a row (unreadable, fields missing or malformed, implausible): a run
    of them longer than ``max_gap_s`` [s] leaves a hole in the window as a gap in the clock does,
    and the window starts again at the next usable state. Both monitors keep one, so that they
    restart their windows on the same inputs whether or not the refused ones advanced the clock."""

    def __init__(self, max_gap_s: float) -> None:
        self.max_gap_s = max_gap_s
        self._since_s = math.nan  # the first refused state of the run

    def refused(self, time_s: float) -> None:
        if math.isnan(self._since_s) and math.isfinite(time_s):
            self._since_s = time_s

    def clear(self) -> None:
        self._since_s = math.nan

    def usable(self, time_s: float) -> str | None:
        """A usable state at ``time_s`` ends the run: the reason to start the window again, or None."""
        since, self._since_s = self._since_s, math.nan
        if time_s - since > self.max_gap_s:  # False for NaN: no run
            return f"stale input: no usable state for {time_s - since:.3f} s"
        return None


class HeldStateWatch:
    """Whether a state source is holding its last state: states marked ``held``
    (:attr:`models.state.RobotState.held`, or a dict's ``"held": True``) handed in for more than
    ``max_gap_s`` [s] of the input's clock. The state estimator hands back its last estimate so
    marked while it refuses readings (a dead IMU: every gyro reading NaN), and a monitor that
    sampled it as new said OK to the fall. The mark, not the stamps or the object: a state of
    another clock, a dummy stamp with the time given apart, or a caller's one state object
    refilled in place each tick is no held state."""

    def __init__(self, max_gap_s: float) -> None:
        self.max_gap_s = max_gap_s
        self.reset()

    def reset(self) -> None:
        self._since_s = math.nan  # when the held states began
        self.held = False  # the last look found the state held (cleared by a new one)
        self.began = False  # the last look started a run of stale looks (the window starts again)
        self.ended = False  # the last look ended one (a new state after held ones)

    def look(self, state: object, time_s: float) -> str | None:
        """The reason ``state`` at ``time_s`` is stale, or None (not held, or held briefly)."""
        was_held = self.held
        self.began = self.ended = False
        if not held_mark(state):
            self._since_s, self.held, self.ended = math.nan, False, was_held
            return None
        if math.isnan(self._since_s) or time_s < self._since_s:
            # The first held state, or the clock set back (its age went negative: a dead IMU read
            # as fresh again): timed from here, still stale if it was.
            self._since_s = time_s - (self.max_gap_s + 1e-9 if self.held else 0.0)
        age = time_s - self._since_s
        if not age > self.max_gap_s:
            return None
        self.held, self.began = True, not was_held
        return f"stale state: the source has held its last state for {age:.3f} s"


def monitor_threshold(model: FallPredictor, config: MonitorConfig) -> float:
    """The alarm threshold ``config`` asks of ``model``: its own, a given one, or the one at a
    false-alarm rate off the model's curve (a model without one refused, naming ``alarm_fpr``)."""
    if config.threshold is not None:
        return config.threshold
    if config.alarm_fpr is None:
        return model.threshold
    try:
        threshold = model.threshold_at_fpr(config.alarm_fpr)
    except InvalidConfigError as exc:  # past the model's curve
        raise InvalidConfigError(f"alarm_fpr: {exc}", "alarm_fpr") from None
    if threshold is None:
        raise InvalidConfigError(
            "alarm_fpr: the model carries no false-alarm curve (one made before curves gets it from "
            "`safety-monitor curve --model DIR --data TRAINING_SET --out DIR`); give a threshold instead",
            "alarm_fpr",
        )
    return threshold


class FallMonitor(MonitorFrontEnd):
    """Online fall predictor for one robot. Also a control-loop plugin (``on_tick``).

    ``refused_gap_s``: how long due states may be refused in a row before the window starts
    again [s] (RefusedStateWatch; default the config's ``max_gap_s``: ProcessMonitor's worker,
    whose clock judges no gaps, is given its caller's)."""

    def __init__(
        self,
        model: FallPredictor | str | Path,
        spec: RobotSpec,
        config: MonitorConfig | None = None,
        *,
        refused_gap_s: float | None = None,
    ) -> None:
        check_monitor_arguments(spec, config)
        super().__init__(config)
        self._refused_gap_s = self.config.max_gap_s if refused_gap_s is None else float(refused_gap_s)
        self.spec = spec
        if isinstance(model, str | Path):
            self.model = load_predictor(model, robot=spec.name)  # checked on load, another robot's refused
        elif isinstance(model, FallPredictor):
            check_predictor(model)  # a predictor built in memory is refused as a file would be
            if model.robot != spec.name:
                raise PredictorFileError(f"the model was trained for {model.robot!r}, not {spec.name!r}", "robot")
            self.model = model
        else:
            raise InvalidConfigError(
                f"model must be a model directory or a FallPredictor, got {type(model).__name__}", "model"
            )
        check_spec_for_model(spec, self.model.robot)
        # The capture point's margin only for a model that reads it or the capture-point rule (its
        # hull costs 7-18 us a sample).
        rule = self.config.capture_point_rule
        margin = rule or "capture_point_margin_m" in FEATURE_SETS[self.model.feature_set].lead_time
        self.features = FeatureExtractor(spec, capture_point_margin=margin)
        # The rule: -margin >= threshold for RULE_DEBOUNCE samples (learning.baselines' capture_point).
        self._rule_threshold = self.model.baseline_thresholds.get("capture_point") if rule else None
        self._rule_run = 0  # samples in a row over the rule's threshold
        self.nq, self.nv = int(self.features.model.nq), int(self.features.model.nv)
        self.bounds = StateBounds(self.features.model, self.config.plausibility)
        if rule and self._rule_threshold is None:
            raise InvalidConfigError(
                "capture_point_rule: the model stores no baselines.capture_point threshold", "capture_point_rule"
            )
        m = self.model
        self.period_s = 1.0 / m.sample_rate_hz
        self.threshold = monitor_threshold(m, self.config)
        self._classifier = NumpyCnn(m.classifier, m.window)
        self._lead_classifier = NumpyCnn(m.lead_time_classifier, m.window)
        self._regressor = NumpyCnn(m.regressor, m.window)
        n_clf = m.classifier_config.features
        self._n_clf = n_clf
        n_lead = m.lead_time_config.features
        # Each sample is written twice (at i and i + window) so the last window is always the
        # contiguous slice [i + 1, i + 1 + window): no copy, no allocation per sample.
        self._buffer = np.zeros((2 * m.window, n_lead), dtype=np.float32)
        self._initial64 = np.zeros(n_lead)
        self._scratch = np.zeros(FeatureExtractor.size)
        # The model's features are a selection of the extractor's (all of them for "omni").
        columns = FEATURE_SETS[m.feature_set].lead_time_columns
        self._columns = None if np.array_equal(columns, np.arange(FeatureExtractor.size)) else columns
        self._selected = np.zeros(len(columns))  # the selection's buffer: no allocation per sample
        if len(columns) != n_lead:
            raise PredictorFileError(
                f"the model's lead-time network takes {n_lead} features, its feature set {len(columns)}",
                "lead_time.features",
            )
        # A spread sample's state, copied (the caller may reuse its arrays), between its stages.
        self._held = RobotState(0.0, np.zeros(self.nq), np.zeros(self.nv), np.zeros((2, 6)), np.zeros(self.nv - 6))
        self._x_clf = np.zeros((m.window, n_clf), dtype=np.float32)
        # The same float32 arithmetic as MinMaxScaler.transform: online equals offline exactly.
        self._clf_min, self._clf_span = m.classifier_scaler.minimum, m.classifier_scaler.span
        self._lead_min, self._lead_span = m.lead_time_scaler.minimum, m.lead_time_scaler.span
        # Networks that read their window in the DCM's frame (models.dcm_frame) turn it about the
        # run's first sample (zeros when the window already had it subtracted).
        self._clf_frame, self._lead_frame = m.classifier_dcm_frame, m.lead_time_dcm_frame
        self._origin = np.zeros(n_lead) if m.subtract_initial else self._initial64
        # One pass of each network now, so the first alarm does not also pay the first call.
        self._classifier.one(self._x_clf)
        self._lead_classifier.one(self._buffer[: m.window])
        self._regressor.one(self._buffer[: m.window])
        self.reset()

    # --- state ----------------------------------------------------------------------------------
    def reset(self) -> None:
        """Clear the window and the latched alarm."""
        self.status = MonitorStatus.WARMING_UP
        self.alarm: FallAlarm | None = None
        self.last_probability: float | None = None
        self.samples = 0
        self.inferences = 0
        self._index = 0
        self._last_time_s: float | None = None
        self._behind = 0
        self._grid = SampleGrid(self.period_s)
        self._pending_s: float | None = None  # time of a sampled window not yet classified
        self._stage = 0  # a spread sample's next stage: 0 none, 1 body, 2 contact point, 3 margin
        self._geometry: SoleGeometry | None = None
        self._corners: SupportCorners | None = None
        self.last_reason: str | None = None
        self._internal_error: str | None = None
        self._failing = False  # the last sample's features or its window's classification failed
        self._source_watch = HeldStateWatch(self.config.max_gap_s)
        self._refused = RefusedStateWatch(self._refused_gap_s)
        self._restarted_at_s = math.nan  # a stale gap's restart: its tick has no state due yet

    def _parse(self, state: RobotState | Mapping[str, object], time_s: float | None) -> RobotState | str:
        if isinstance(state, RobotState):
            fields: tuple[object, object, object, object, object] = (
                state.time_s if time_s is None else time_s,
                state.q,
                state.v,
                state.sole_wrenches,
                state.tau,
            )
        elif isinstance(state, Mapping):
            missing = [k for k in ("q", "v", "sole_wrenches", "tau") if k not in state]
            if time_s is None and "time_s" not in state:
                missing.append("time_s")
            if missing:
                return f"missing field: {', '.join(missing)}"
            stamp = time_s if time_s is not None else state["time_s"]
            fields = (stamp, state["q"], state["v"], state["sole_wrenches"], state["tau"])
        else:
            return f"malformed field: state is a {type(state).__name__}"
        try:
            # Real floating point only: booleans or integers converted to 0/1 would pass every
            # later check and read as a state (seen: false alarms on boolean arrays).
            for name, value in zip(("q", "v", "sole_wrenches", "tau"), fields[1:], strict=True):
                if (bad := floating_point_field(name, value)) is not None:
                    return bad
            wrenches = np.asarray(fields[3], dtype=float)
            if wrenches.shape not in ((2, 6), (12,)):
                return f"bad field sole_wrenches: shape {wrenches.shape}, expected (2, 6)"
            parsed = RobotState(
                float(fields[0]),  # type: ignore[arg-type]
                np.asarray(fields[1], dtype=float),
                np.asarray(fields[2], dtype=float),
                wrenches.reshape(2, 6),
                np.asarray(fields[4], dtype=float),
            )
            parsed.validate(self.nq, self.nv)
        except SafetyMonitorError as exc:
            return f"bad field {exc.field}: {exc}"
        except (TypeError, ValueError) as exc:
            return f"malformed field: {exc}"
        implausible = self.bounds.reason(parsed.q, parsed.v, parsed.sole_wrenches, parsed.tau)
        return parsed if implausible is None else implausible

    @property
    def missed_samples(self) -> int:
        """Grid points since :meth:`reset` that no input came near enough to sample (a late
        input a whole period after its point; gaps over ``max_gap_s`` count as stale instead):
        see :class:`SampleGrid`."""
        return self._grid.missed

    @property
    def stage_due(self) -> int:
        """A spread sample's next stage: 0 none, 1 the body's features, 2 the contact point, 3 the
        capture point's margin (``MonitorConfig.spread_sample``)."""
        return self._stage

    # --- the per-tick path ------------------------------------------------------------------------
    def sample_due(self, time_s: float) -> bool:
        """Whether a state at ``time_s`` would be sampled (else only the clock advances)."""
        return self._grid.due(time_s)

    def _clock(self, time_s: object) -> tuple[float, MonitorStatus | None]:
        """Timestamp checks; a status when the input must stop here."""
        if type(time_s) is float:  # the loop's own (the checks below cost 1-2 us a tick)
            pass
        elif time_s is None:
            return float("nan"), self._degrade("missing field: time_s", float("nan"))
        elif not is_number(time_s):
            # A string "1" would parse: a number in another type is no timestamp.
            return float("nan"), self._degrade(f"bad field time_s: {type(time_s).__name__}, not a number", math.nan)
        try:
            t = float(time_s)
        except OverflowError:  # an integer past a float's range
            return math.nan, self._degrade("bad field time_s: past a float's range", math.nan)
        if (fatal := self._internal_error) is not None:
            return t, self._degrade(fatal, t)
        if not math.isfinite(t):
            return t, self._degrade("bad field time_s: not finite", t)
        last = self._last_time_s
        if last is not None:
            if t <= last:
                if t == last:  # a reading published twice: skipped, not bad input
                    self.repeated += 1
                    return t, self.status
                if self._behind_clock(t, last):
                    self._restart_window()  # the clock was set back: the next input starts the window
                    self._last_time_s = t
                return t, self.status
            if t - last > self.config.max_gap_s:
                # Stale: the window no longer describes one continuous motion; start it again.
                self._restart_window()
                self._restarted_at_s = t
                self._behind = 0
                self._last_time_s = t
                self._degrade(f"stale input: gap of {t - last:.3f} s", t)
                return t, None
        if self._behind:
            self._behind = 0
        self._last_time_s = t
        return t, None

    def _refuse(self, reason: str, time_s: float) -> MonitorStatus:
        """A due state refused: degraded, and counted toward a hole in the window (RefusedStateWatch)."""
        self._refused.refused(time_s)
        return self._degrade(reason, time_s)

    def _restart_window(self) -> None:
        self._refused.clear()  # a hole before the restart is no hole in the new window
        self.samples = 0
        self._failing = False  # the next window is judged on its own
        self._stage = 0  # a spread sample from before is dropped with the window
        self._grid.restart()

    def restart_clock(self) -> None:
        """Take the next input's timestamp as the clock's start, whatever it is: the window starts
        again, a latched alarm stays (a clock known to have been set back; :class:`ProcessMonitor`
        tells its worker so)."""
        self._restart_window()
        self._last_time_s = None
        self._behind = 0

    def advance(self, time_s: float) -> MonitorStatus:
        """A tick without a new state (between samples): timestamp checks only, no allocation."""
        t, stop = self._clock(time_s)
        if stop is not None:
            return stop
        if (self._stage or self._pending_s is not None) and (failed := self._guarded(self._next_work, t)) is not None:
            return failed
        if self.alarm is None and self.sample_due(t) and t != self._restarted_at_s:
            # (A gap's restart on this tick opened the grid: the loop decided on no state before it.)
            return self._refuse("missing field: state due at this time", t)
        if self.status is MonitorStatus.DEGRADED:
            self.status = self._settled()
        return self.status

    def status_between_samples(self) -> MonitorStatus:
        """The status this monitor reports from now until its next sample: DEGRADED while an
        internal error latches (every input is refused until :meth:`reset`) or while the last
        sample's features or classification failed; else ALARM, WARMING_UP or OK."""
        return MonitorStatus.DEGRADED if self._internal_error is not None else self._settled()

    def _settled(self) -> MonitorStatus:
        """The status between samples: DEGRADED while the last sample's features or its window's
        classification failed (OK says a window was classified and safe, not that one was tried)."""
        if self.alarm is not None:
            return MonitorStatus.ALARM
        if self._source_watch.held:  # the source holds its last state (HeldStateWatch)
            return MonitorStatus.DEGRADED
        if self.samples < self.model.window:
            return MonitorStatus.WARMING_UP
        return MonitorStatus.DEGRADED if self._failing else MonitorStatus.OK

    def update(
        self, state: RobotState | Mapping[str, object], time_s: float | None = None, defer: bool = False
    ) -> MonitorStatus:
        """Take one state: a RobotState, or a dict with q, v, sole_wrenches, tau (and time_s).

        ``time_s`` [s] overrides the state's own timestamp. Between two samples only the clock
        advances; on a sample the features go into the window and, once it is full, the
        classifier runs (on the next call instead with ``defer``, as the loop plugin does).
        """
        if not isinstance(state, RobotState | Mapping):
            stamp_s = time_s if isinstance(time_s, float) else math.nan
            kind = type(state).__name__
            return self._degrade(f"malformed field: state is a {kind}, not a RobotState or a dict", stamp_s)
        stamp = time_s if time_s is not None else getattr(state, "time_s", None)
        if stamp is None and isinstance(state, Mapping):
            stamp = state.get("time_s")
        return self._take(state, stamp, defer, spread=False)

    def take_sample(self, state: RobotState | Mapping[str, object], time_s: float) -> MonitorStatus:
        """:meth:`update` with ``state`` sampled whatever this monitor's grid says: for a caller
        that keeps the sampling grid itself (:class:`ProcessMonitor`'s worker, fed only the
        samples its control thread chose)."""
        self._grid.restart()
        return self.update(state, time_s)

    def _take(
        self, state: RobotState | Mapping[str, object], stamp: object, defer: bool, spread: bool
    ) -> MonitorStatus:
        """:meth:`update`; with ``spread`` a sample is only read, checked and held (its features
        come on the next calls, one stage each: :meth:`_next_work`)."""
        t, stop = self._clock(stamp)
        if stop is not None:
            return stop
        # The last sample's work is done before a new state is taken (one piece a tick between
        # samples, all of it when the next one comes first).
        while self._stage or self._pending_s is not None:
            if (failed := self._guarded(self._next_work, t)) is not None:
                return failed
        if not self.sample_due(t) or self.alarm is not None:
            # Between samples only the clock runs; so it does once the alarm is latched (reset()
            # restarts the window anyway).
            if self.status is MonitorStatus.DEGRADED:
                self.status = self._settled()
            return self.status
        if (stale := self._source_watch.look(state, t)) is not None:
            # A source holding its last state (HeldStateWatch): no sample, the grid slot taken
            # (looked at again at the sampling rate), the window started again once; DEGRADED,
            # between samples too, until a new state comes.
            self._grid.take(t)
            if self._source_watch.began:
                self._restart_window()
            return self._degrade(stale, t)
        parsed = self._parse(state, t)
        if isinstance(parsed, str):
            return self._refuse(parsed, t)
        if (hole := self._refused.usable(t)) is not None:
            self._restart_window()  # this state is the first of the new window
            self._degrade(hole, t)
        skipped = self._grid.take(t)
        unexplained = self._hole_unexplained(skipped)
        if spread:
            self._hold(parsed)
        else:

            def sample() -> None:
                self._sample(parsed)
                if not defer:
                    self._infer()  # a no-op unless the sample completed a window

            if (failed := self._guarded(sample, t)) is not None:
                return failed
        if unexplained:  # after the sample: its status is DEGRADED (or ALARM), whatever the window says
            self._degrade_missed(skipped, self.period_s, t)
        return self.status

    def _guarded(self, work: Callable[[], object], time_s: float) -> MonitorStatus | None:
        """Run ``work``; an exception never reaches the caller's loop: it is degraded, counted
        and returned as the status (None when all went well). An internal error latches
        DEGRADED until :meth:`reset`: the pipeline that raised once cannot be trusted to report
        OK on the next sample."""
        try:
            work()
        except Exception as exc:
            self._pending_s = None
            self._stage = 0
            self._internal_error = f"internal error: {type(exc).__name__}: {exc}"
            return self._degrade(self._internal_error, time_s)
        return None

    def _hold(self, state: RobotState) -> None:
        """A spread sample: ``state`` copied, its features due on the next calls."""
        held = self._held
        for buffer, value in (
            (held.q, state.q),
            (held.v, state.v),
            (held.sole_wrenches, state.sole_wrenches),
            (held.tau, state.tau),
        ):
            np.copyto(buffer, value)
        self._held = RobotState(state.time_s, held.q, held.v, held.sole_wrenches, held.tau)
        self._stage = 1

    def _next_work(self) -> None:
        """The next piece of pending work: a spread sample's next stage, else the classifier."""
        if self._stage == 1:
            held = self._held
            self._geometry = self.features.body(held.q, held.v, held.tau, self._scratch)
            self._stage = 2
        elif self._stage == 2:
            assert self._geometry is not None
            self._corners = self.features.contact(self._geometry, self._held.sole_wrenches, self._scratch)
            self._stage = 3
        elif self._stage == 3:
            assert self._corners is not None
            self._stage = 0
            self._commit(self.features.margin(self._corners, self._scratch), self._held.time_s)
        elif self._pending_s is not None:
            self._infer()

    def _sample(self, state: RobotState) -> None:
        """The features of ``state`` into the window; the window marked for the classifier."""
        features = self.features.extract(state.q, state.v, state.sole_wrenches, state.tau, self._scratch)
        self._commit(features, state.time_s)

    def _commit(self, features: np.ndarray, time_s: float) -> None:
        """A sample's features (all of the extractor's) into the window."""
        m = self.model
        w = m.window
        margin = float(features[_MARGIN])  # read from the full vector, before the model's selection
        if self._columns is not None:
            features = np.take(features, self._columns, out=self._selected)
        if self.samples == 0:
            self._initial64[:] = features
        if m.subtract_initial:
            features -= self._initial64  # in float64 and then cast, as the offline windows
        largest = float(np.abs(features).max())
        if not largest < _FLOAT32_MAX:  # NaN, inf, or a finite input (1e39 rad/s) past float32
            # Kept out of the window, or it would blind the classifier for a whole window while
            # reporting OK.
            self._failing = True
            self._degrade("bad features: not finite in float32", time_s)
            return
        if self._rule_threshold is not None:
            # The rule's run of samples restarts with the window (a reset, a stale gap).
            over = -margin >= self._rule_threshold
            self._rule_run = (self._rule_run + 1 if self.samples else 1) if over else 0
        i = self._index
        row = self._buffer[i]
        row[:] = features
        self._buffer[i + w] = row
        self._index = (i + 1) % w
        self.samples += 1
        if self.samples < w:
            self.status = MonitorStatus.ALARM if self.alarm else MonitorStatus.WARMING_UP
        elif self.alarm is not None:
            self.status = MonitorStatus.ALARM
        else:
            self._pending_s = time_s
            self.status = MonitorStatus.OK  # a good sample clears DEGRADED; the classifier decides next

    def _infer(self) -> None:
        """The classifier on the last window; on the first probability over the threshold, the
        lead-time components and the alarm (with the window's sample time)."""
        m = self.model
        time_s = self._pending_s
        self._pending_s = None
        if time_s is None or self.alarm is not None:
            return
        w = m.window
        window = self._buffer[self._index : self._index + w]
        x = self._x_clf
        clf_window = window[:, : self._n_clf]
        if self._clf_frame is not None:
            clf_window = self._clf_frame.rotate(clf_window, self._origin[: self._n_clf])
        np.subtract(clf_window, self._clf_min, out=x)
        np.divide(x, self._clf_span, out=x)
        logit = float(self._classifier.one(x)[0])
        if not math.isfinite(logit):
            self._failing = True
            self._degrade("bad features: classifier output not finite", time_s)
            return
        self._failing = False
        probability = 1.0 / (1.0 + math.exp(-logit)) if logit > -700 else 0.0
        self.last_probability = probability
        self.inferences += 1
        by_rule = self._rule_run >= RULE_DEBOUNCE
        if probability >= self.threshold or by_rule:
            lead_window = window if self._lead_frame is None else self._lead_frame.rotate(window, self._origin)
            xl = (lead_window - self._lead_min) / self._lead_span
            # Within [0, 1] s the regressor; else the interval's infimum, as in the paper. A NaN or
            # an overflow out of either network does not make the lead: the fall is called all
            # the same (the classifier's verdict stands) with the soonest, 0 s, and counted.
            logits = self._lead_classifier.one(xl)
            finite = bool(np.isfinite(logits).all())
            interval = int(m.lead_time_interval(logits)) if finite else 0
            if interval == 0:
                regressed = float(self._regressor.one(xl)[0])
                finite = finite and math.isfinite(regressed)
                lead = min(max(regressed, 0.0), 1.0)
            else:
                lead = float(interval)
            if not finite:
                interval, lead = 0, 0.0
                self.degraded["lead-time outputs not finite"] += 1
                self.last_reason = "lead-time outputs not finite: the alarm's lead set to 0 s"
            reason = CAPTURE_POINT_REASON if probability < self.threshold else FAULT_REASON
            self.alarm = FallAlarm(time_s, probability, lead, INTERVALS[interval], reason)
            self.status = MonitorStatus.ALARM
        else:
            self.status = MonitorStatus.OK

    # --- control-loop plugin ------------------------------------------------------------------------
    def wants_state(self, time_s: float) -> bool:
        """Whether a tick at ``time_s`` will take a state (the loop builds it only then)."""
        return self.alarm is None and self.sample_due(time_s)

    def _serve_tick(self, tick: Tick) -> None:
        """Plugin work: the full state is built only on the ticks that sample it."""
        if self.wants_state(tick.time_s):
            try:
                state = tick.state()
            except Exception as exc:  # the loop's state source failed: no input this tick, never a raise
                # The tick's time judged first, as ProcessMonitor judges it: the hole in the window
                # is then measured from the first refused state in both (RefusedStateWatch).
                t, stop = self._clock(tick.time_s)
                if stop is None:
                    self._refuse(f"state unavailable: {type(exc).__name__}: {exc}", t)
                return
            self._take(state, tick.time_s, defer=True, spread=self.config.spread_sample)
        else:
            self.advance(tick.time_s)

"""The fall monitor in a worker process: for control loops with a tight per-tick budget.

:class:`ProcessMonitor` is a loop plugin like :class:`~safety_monitor.runtime.monitor.FallMonitor`, whose
work (features, classifier, lead time) runs in a spawned process. On a sampling tick the control
thread copies the state into shared memory and sends the worker a 9-byte request (its kind and
the sample's number, one atomic pipe write); from the first tick at
least ``latency_s`` after the sample on, each tick looks (without waiting) whether the verdict is
there and takes it when it is: a late worker gives a late verdict, its age reported
(``verdict_age_s``, ``max_verdict_age_s``, ``late_ticks``), and one later than ``timeout_s`` makes
the status DEGRADED; the control thread is never held. Samples keep being posted on their grid
while verdicts are pending, into a ring of slots that holds ``timeout_s`` of them: a worker that
catches up classifies the same windows as the in-thread monitor, none with a hole (but for a
state the worker refuses, implausible though finite: in real time its grid slot is lost, where
the in-thread monitor samples the next tick). The control thread judges the input stream
(timestamps, gaps, sizes, finiteness; in lockstep the plausibility gate too) as the in-thread
monitor does, a refused state leaving its grid slot open for the next tick's, and tells the
worker when its window must start again; the worker checks the rest (plausibility, features).
``simulation_lockstep=True`` instead waits on the due tick for the verdict (up to
``timeout_s``), so that the tick an alarm reaches the loop does not depend on scheduling and the
same seed gives the same trajectory: for simulations only, never for a robot. The alarm keeps the
sample's time, as the in-process monitor's does.

In real-time mode the worker looks for a posted sample every ``worker_poll_s`` (0.5 ms) instead of
sleeping in a read of the pipe: a write that wakes a sleeping process costs the writer the
wake-up (30-70 us on this project's virtual machines), a write nobody waits on a few
microseconds (``benchmarks/monitor_modes.py`` compares the two). The verdict is due
``latency_s`` (5 ms) after the sample, so on a robot the poll delays nothing the loop sees;
``worker_poll_s=0`` restores the sleeping read. In lockstep the worker always sleeps in the read:
the control thread waits for it there anyway.

A worker that dies or answers late makes the status DEGRADED with a counted reason, never an
exception in the loop (one that cannot start raises :class:`WorkerStartError` from the
constructor, before any loop runs); ``MonitorConfig.degraded_policy="alarm"`` turns that into an alarm.
Call :meth:`close` (or use it as a context manager) to stop the worker and free the memory.

The slots and the verdict block are shared without locks: each is written with its sequence
number last (set to -1 first) and read between two looks at that number. This relies on stores
becoming visible in program order, as on x86-64; on a weaker memory model (aarch64) a slot or a
verdict could be read torn, and the reads would need fences.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import select
import struct
import time
import weakref
from collections import deque
from collections.abc import Mapping
from dataclasses import asdict, replace
from multiprocessing import shared_memory
from multiprocessing.connection import Connection
from pathlib import Path
from types import TracebackType

import numpy as np

from controller.plugins import Tick
from models.plausibility import StateBounds, state_arrays_problem
from models.state import RobotState
from robots.errors import InvalidConfigError, WorkerStartError
from robots.numbers import finite_float, is_number
from robots.pinocchio_model import build_pinocchio_model
from robots.spec import RobotSpec
from safety_monitor.runtime.monitor import (
    FallMonitor,
    HeldStateWatch,
    RefusedStateWatch,
    SampleGrid,
    held_mark,
    monitor_threshold,
)
from safety_monitor.runtime.predictor_files import load_predictor_and_digest
from safety_monitor.runtime.verdict import (
    FallAlarm,
    MonitorConfig,
    MonitorFrontEnd,
    MonitorStatus,
    Verdict,
    check_monitor_arguments,
    check_spec_for_model,
)

_RESULT = Verdict.SIZE
_DEGRADED = MonitorStatus.DEGRADED
_NO_COMMAND = np.zeros(0)  # update()'s ticks carry no controller command


_REASON_BYTES = 240  # one degradation's reason, UTF-8, NUL-terminated
# The worker's reasons, after the floats: degradation number n (counted from 1) in slot n % this,
# so a verdict that answers several samples brings each one's reason.
_REASONS = 16
# A request, control thread to worker: its kind and the sample's sequence number (0 for the
# others), one atomic pipe write each, so that the worker takes each sample for what it was posted
# as even when the control thread has dropped one in flight and posted the next.
_MESSAGE = struct.Struct("<Bq")
# The monitors with a worker, for a fork's child to disown (multiprocessing answers a process's
# liveness to its parent only: the child's first late verdict raised an AssertionError into its loop).
_LIVE: weakref.WeakSet[ProcessMonitor] = weakref.WeakSet()


def _disown_after_fork() -> None:
    for monitor in list(_LIVE):
        monitor._forked()


os.register_at_fork(after_in_child=_disown_after_fork)
_QUIT, _SAMPLE, _RESET, _RESTART_CLOCK = 0, 1, 2, 3


MAX_TIMEOUT_S = 60.0  # the ring holds timeout_s of samples: 2400 slots at 40 Hz, about 2.4 MB for Talos


def _layout(nq: int, nv: int, slots: int) -> tuple[int, int]:
    """(floats per input slot, total floats): ``slots`` input slots (each: its sample's sequence
    number, the time, q, v, the sole wrenches, tau) and the result block. The reason's bytes
    follow the floats."""
    slot = 2 + nq + nv + 12 + (nv - 6)
    return slot, slots * slot + _RESULT


def _write_reason(area: np.ndarray, reason: str) -> None:
    text = reason.encode("utf-8", "replace")[: _REASON_BYTES - 1]
    area[: len(text)] = np.frombuffer(text, dtype=np.uint8)
    area[len(text)] = 0


def _read_reason(area: np.ndarray) -> str:
    raw = area.tobytes()
    return raw.split(b"\x00", 1)[0].decode("utf-8", "ignore")


def _serve(
    model: str,
    digest: str,
    spec: RobotSpec,
    config: dict[str, object],
    shm_name: str,
    request: Connection,
    done: Connection,
    poll_s: float,
    slots: int,
) -> None:
    """The worker: a FallMonitor fed from shared memory. The request pipe carries one
    :data:`_MESSAGE` per request (a kind: quit, sample, reset the monitor for a new episode,
    restart its clock after the control thread's was set back; and the sample's number), the
    done pipe one byte per verdict (raw reads and writes, each a memory barrier between the two
    processes). A sample whose slot no longer holds its number (dropped in flight, or overwritten
    by a later one) is skipped. With ``poll_s`` > 0 the worker looks at
    the request pipe every ``poll_s`` instead of sleeping in a read, so that the control thread's
    write does not have to wake it. The model's files must hash to ``digest``, the bytes the
    parent loaded: else the worker answers "m" and stops (files replaced in between). The
    worker's monitor sees only the samples, in order, and never judges the gaps between them:
    the control thread sees every input and says when the window must start again."""
    shm = shared_memory.SharedMemory(name=shm_name)
    request_fd, done_fd = request.fileno(), done.fileno()
    if poll_s > 0:
        os.set_blocking(request_fd, False)
    try:
        predictor, seen = load_predictor_and_digest(model, spec.name)
        if seen != digest:
            os.write(done_fd, b"m")
            return
        given = MonitorConfig(**config)  # type: ignore[arg-type]
        sampled = replace(given, max_gap_s=math.inf)
        # The caller's spec itself (its soles, its joints), not the registry's of that name; the
        # states it refuses (implausible ones, in real time: the control thread checks the bounds
        # in lockstep only) restart its window after the caller's max_gap_s, as the thread's do.
        monitor = FallMonitor(predictor, spec, sampled, refused_gap_s=given.max_gap_s)
        nq, nv = monitor.nq, monitor.nv
        slot, total = _layout(nq, nv, slots)
        memory = np.ndarray((total,), dtype=np.float64, buffer=shm.buf)
        result = memory[slots * slot : slots * slot + _RESULT]
        reasons = np.ndarray((_REASONS, _REASON_BYTES), dtype=np.uint8, buffer=shm.buf, offset=8 * total)
        reported = 0  # degradations whose reason the control thread has been given
        os.write(done_fd, b"r")
        while True:
            try:
                message = os.read(request_fd, _MESSAGE.size)
            except BlockingIOError:  # nothing posted yet (polling only)
                time.sleep(poll_s)
                continue
            if len(message) != _MESSAGE.size:
                break  # the pipe closed
            kind, seq = _MESSAGE.unpack(message)
            if kind == _QUIT:
                break
            if kind == _RESET:
                monitor.reset()
                continue
            if kind == _RESTART_CLOCK:
                monitor.restart_clock()
                continue
            here = memory[(seq % slots) * slot : (seq % slots + 1) * slot]
            x = here.copy()
            if not int(x[0]) == int(here[0]) == seq:
                continue  # dropped in flight (a reset, a timeout) or overwritten since: skipped
            a, b = 2 + nq, 2 + nq + nv
            state = {"q": x[2:a], "v": x[a:b], "sole_wrenches": x[b : b + 12], "tau": x[b + 12 :]}
            status = monitor.take_sample(state, float(x[1]))
            degraded = sum(monitor.degraded.values())
            for number in range(reported + 1, degraded + 1):  # before the verdict, which publishes them
                _write_reason(reasons[number % _REASONS], monitor.last_reason or "")
            reported = degraded
            Verdict(seq, status, monitor.alarm, degraded, monitor.status_between_samples()).write(result)
            os.write(done_fd, b"d")
    except (EOFError, OSError, KeyboardInterrupt):
        pass
    finally:
        shm.close()


def _stop_worker(
    process: multiprocessing.process.BaseProcess,
    request: Connection,
    done: Connection,
    shm: shared_memory.SharedMemory,
    open_flag: list[bool],
) -> None:
    """Stop the worker (asked, then terminated), close the pipes, free the shared memory: a
    monitor's close, or its finalizer when it was dropped unclosed (no reference to the monitor)."""
    open_flag[0] = False
    if process.is_alive():
        with contextlib.suppress(OSError):  # closed, or full (a hung worker): it is stopped below
            os.write(request.fileno(), _MESSAGE.pack(_QUIT, 0))
        process.join(1.0)
        if process.is_alive():
            process.terminate()
            process.join(0.5)
        if process.is_alive():  # a stopped process keeps SIGTERM pending
            process.kill()
            process.join(0.5)
    request.close()
    done.close()
    with contextlib.suppress(FileNotFoundError):
        shm.close()
        shm.unlink()


class ProcessMonitor(MonitorFrontEnd):
    """FallMonitor in a worker process, as a control-loop plugin (see the module doc)."""

    def __init__(
        self,
        model: str | Path,
        spec: RobotSpec,
        config: MonitorConfig | None = None,
        latency_s: float = 0.005,
        timeout_s: float = 0.25,
        start_timeout_s: float = 120.0,
        simulation_lockstep: bool = False,
        worker_poll_s: float = 0.0005,
    ) -> None:
        if not isinstance(model, str | Path):
            raise InvalidConfigError(
                f"model must be a model directory (the worker loads its files), got {type(model).__name__}", "model"
            )
        check_monitor_arguments(spec, config)
        if not isinstance(simulation_lockstep, bool):  # "no" would be true: blocking waits on a robot
            raise InvalidConfigError("simulation_lockstep must be True or False", "simulation_lockstep")
        for name, value in (
            ("latency_s", latency_s),
            ("timeout_s", timeout_s),
            ("start_timeout_s", start_timeout_s),
            ("worker_poll_s", worker_poll_s),
        ):
            if finite_float(value) is None:  # 10**400 too: math.isfinite would raise OverflowError
                raise InvalidConfigError(f"{name} must be a finite number of seconds, got {value!r:.40}", name)
        super().__init__(config)
        self.spec = spec  # the loop refuses it on another robot's scene
        # Another robot's model: refused here, not in the worker; the worker loads the same bytes.
        trained, digest = load_predictor_and_digest(model, robot=spec.name)
        check_spec_for_model(spec, trained.robot)
        # A rate asked of a model without a curve: likewise. The worker's monitor alarms at this.
        self.threshold = monitor_threshold(trained, self.config)
        if self.config.capture_point_rule and "capture_point" not in trained.baseline_thresholds:
            raise InvalidConfigError(
                "capture_point_rule: the model stores no baselines.capture_point threshold", "capture_point_rule"
            )
        self.period_s = 1.0 / trained.sample_rate_hz
        if not 0 < latency_s < self.period_s:
            raise InvalidConfigError(f"latency_s must be in (0, {self.period_s:g}) s", "latency_s")
        if not latency_s < timeout_s <= MAX_TIMEOUT_S:  # under the latency every verdict would be late
            raise InvalidConfigError(
                f"timeout_s must be in (latency_s = {latency_s:g}, {MAX_TIMEOUT_S:g}] s", "timeout_s"
            )
        if not start_timeout_s > 0:
            raise InvalidConfigError("start_timeout_s must be positive", "start_timeout_s")
        if not 0 <= worker_poll_s < latency_s:
            raise InvalidConfigError(f"worker_poll_s must be in [0, latency_s = {latency_s:g}) s", "worker_poll_s")
        self.latency_s, self.timeout_s = float(latency_s), float(timeout_s)
        self.simulation_lockstep = simulation_lockstep
        pin_model = build_pinocchio_model(spec)
        self._nq, self._nv = int(pin_model.nq), int(pin_model.nv)
        # In lockstep the plausibility gate here too, as the thread's monitor refuses an
        # implausible state: the grid slot stays open for the next tick's, and the alarms are the
        # thread's to the sample (refused in the worker, the slot was lost: a fall's alarm 24-72 ms
        # later). In real time the worker's gate alone: here it cost the sampling tick 20-30 us
        # (benchmarks/monitor_tick.py --monitor process), and a glitch's slot is lost.
        self._gate = StateBounds(pin_model, self.config.plausibility) if simulation_lockstep else None
        # Slots for every sample that can be in flight before the oldest times out, and two more.
        self._slots = math.ceil(self.timeout_s / self.period_s) + 2
        self._slot, total = _layout(self._nq, self._nv, self._slots)
        self._shm = shared_memory.SharedMemory(create=True, size=8 * total + _REASONS * _REASON_BYTES)
        try:
            self._start(model, digest, spec, total, float(start_timeout_s), float(worker_poll_s))
        except BaseException:
            self._release()
            raise
        self._reset_local()

    def _start(
        self, model: str | Path, digest: str, spec: RobotSpec, total: int, start_timeout_s: float, worker_poll_s: float
    ) -> None:
        """Spawn the worker and wait for it to load the model; a worker that does not start is
        refused here, before any loop runs."""
        self._memory = np.ndarray((total,), dtype=np.float64, buffer=self._shm.buf)
        ring = self._slots * self._slot
        self._result = self._memory[ring : ring + _RESULT]
        self._reasons = np.ndarray((_REASONS, _REASON_BYTES), dtype=np.uint8, buffer=self._shm.buf, offset=8 * total)
        context = multiprocessing.get_context("spawn")
        request_read, self._request = context.Pipe(duplex=False)
        self._done, done_write = context.Pipe(duplex=False)
        self._process = context.Process(
            target=_serve,
            args=(
                str(model),
                digest,
                spec,
                asdict(self.config),
                self._shm.name,
                request_read,
                done_write,
                0.0 if self.simulation_lockstep else worker_poll_s,
                self._slots,
            ),
            daemon=True,
            name="fall-monitor",
        )
        self._process.start()
        request_read.close()
        done_write.close()
        self._request_fd, self._done_fd = self._request.fileno(), self._done.fileno()
        self._dead: str | None = None
        self._dead_pipe = False
        self._in_flight: deque[tuple[int, float]] = deque()  # (seq, time) of the samples posted, unanswered
        self._seq = 0
        self.worker_degraded = 0  # inputs the worker found unusable (their reasons: ``degraded``)
        started = self._wait_byte(start_timeout_s)
        if started == b"m":
            raise WorkerStartError(
                f"the monitor's worker found other files in {model} than the monitor checked: they changed "
                "after it loaded them",
                "model",
            )
        if started != b"r":
            self._process.join(1.0)
            code = self._process.exitcode
            ended = f"exited with code {code}" if code is not None else f"did not answer in {start_timeout_s:g} s"
            raise WorkerStartError(
                f"the monitor's worker process {ended}: a script that builds a ProcessMonitor must do so under "
                '`if __name__ == "__main__":` (the worker is spawned and imports the script), and the model '
                "must load in a fresh interpreter (the worker's traceback is on stderr)",
                "worker" if code is not None else "start_timeout_s",
            )
        os.set_blocking(self._done_fd, False)
        os.set_blocking(self._request_fd, False)  # a hung worker's full pipe must not hold the loop
        # The finalizer holds no reference to the monitor; it clears ``_open`` (a list: a tick's
        # check is an index, not the finalizer's registry lookup).
        self._open = [True]
        self._shutdown = weakref.finalize(
            self, _stop_worker, self._process, self._request, self._done, self._shm, self._open
        )
        _LIVE.add(self)

    def _forked(self) -> None:
        """In a forked child: the worker, its pipes and its shared memory are the parent's. The
        monitor is DEGRADED from now on and touches none of them (not at its close nor at the
        child's exit): a monitor for the child is built in the child."""
        self._dead = "used in a forked child: the worker is the parent process's (build one in the child)"
        self._open = [False]
        self._in_flight.clear()
        self._shutdown.detach()
        self.status = MonitorStatus.ALARM if self.alarm is not None else MonitorStatus.DEGRADED

    def _release(self) -> None:
        """A constructor that failed: the worker stopped, the pipes and the shared memory freed."""
        process = getattr(self, "_process", None)
        if process is not None and process.pid is not None and process.is_alive():
            process.terminate()
            process.join(2.0)
        for pipe in ("_request", "_done"):
            if (connection := getattr(self, pipe, None)) is not None:
                connection.close()
        for view in ("_memory", "_result", "_reasons"):  # views keep the block exported
            self.__dict__.pop(view, None)
        with contextlib.suppress(FileNotFoundError):
            self._shm.unlink()
        with contextlib.suppress(BufferError):
            self._shm.close()

    def _wait_byte(self, timeout_s: float) -> bytes:
        """One byte from the worker, waiting up to ``timeout_s``; b"" on timeout or a closed pipe."""
        try:
            readable, _, _ = select.select([self._done_fd], [], [], timeout_s)
            return os.read(self._done_fd, 1) if readable else b""
        except (BlockingIOError, OSError):
            return b""

    # --- lifecycle ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Clear the latched alarm, the window and the clock, here and in the worker (a new
        episode; the worker takes the reset before the next sample). The verdicts in flight are
        dropped."""
        self._drop_in_flight()
        self._reset_local()
        if self._dead is None:
            self._send(_RESET)

    def _drop_in_flight(self) -> None:
        """Forget the samples in flight and mark their slots, so that a worker that has not read
        them yet skips them (an old episode's or an old clock's states, or ones timed out, whose
        verdicts nobody waits for)."""
        if self._open[0]:  # the block is unmapped once closed or finalized
            for seq, _ in self._in_flight:
                self._memory[(seq % self._slots) * self._slot] = -1.0
        self._in_flight.clear()

    def _reset_local(self) -> None:
        self.alarm: FallAlarm | None = None
        self.status = MonitorStatus.DEGRADED if self._dead else MonitorStatus.WARMING_UP
        self.last_reason = None
        self.samples = 0
        self.inferences = 0  # verdicts collected
        self.verdict_age_s: float | None = None  # sample to collection, the oldest the last verdict answered [s]
        self.max_verdict_age_s = 0.0
        self.late_ticks = 0  # ticks that found a due verdict not there yet (real-time mode)
        self._in_flight.clear()
        self._restart_seq = self._seq  # the last sample posted before the window last restarted
        # What a good input settles a DEGRADED status back to: the last verdict's status (the
        # worker's window), DEGRADED until a verdict comes after a timed-out one.
        self._settled = MonitorStatus.WARMING_UP
        self._last_time_s: float | None = None
        self._behind = 0
        self._grid = SampleGrid(self.period_s)
        self._source_watch = HeldStateWatch(self.config.max_gap_s)
        self._refused = RefusedStateWatch(self.config.max_gap_s)

    @property
    def missed_samples(self) -> int:
        """Grid points no tick came near enough to sample (see :class:`~safety_monitor.runtime.monitor.SampleGrid`)."""
        return self._grid.missed

    @property
    def pending_age_s(self) -> float:
        """How long the oldest sample without a verdict has waited at the last tick's time [s],
        0 with none in flight: a stopped worker shows here on every tick, where
        ``verdict_age_s`` changes only when a verdict comes."""
        if not self._in_flight or self._last_time_s is None:
            return 0.0
        return max(self._last_time_s - self._in_flight[0][1], 0.0)

    def _send(self, kind: int, seq: int = 0) -> None:
        """A request to the worker, never waiting: a closed pipe marks it dead, a full one (a
        worker alive but reading nothing for minutes: thousands of requests) marks it hung."""
        if not self._open[0]:  # closed, or finalized at the interpreter's exit
            self._dead = self._dead or "closed"
            return
        try:
            os.write(self._request_fd, _MESSAGE.pack(kind, seq))
        except BlockingIOError:
            self._dead = "worker not reading: its request pipe is full"
        except OSError:
            self._dead = "worker died"

    def _restart_window(self) -> None:
        """The sampling grid and the worker's window start again from the next sample (a stale
        gap, a clock set back, samples timed out: the window would have a hole)."""
        self._grid.restart()
        self._refused.clear()  # a hole before the restart is no hole in the new window
        self._settled = MonitorStatus.WARMING_UP
        self._restart_seq = self._seq  # verdicts on samples up to this one describe the old window
        self._send(_RESTART_CLOCK)

    def close(self) -> None:
        """Stop the worker and free the shared memory (idempotent). A monitor dropped unclosed
        does this when it is garbage-collected (at the latest when the interpreter exits)."""
        self._shutdown()  # a weakref.finalize: runs once
        self._dead = self._dead or "closed"
        self.status = MonitorStatus.ALARM if self.alarm is not None else MonitorStatus.DEGRADED

    def __enter__(self) -> ProcessMonitor:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()

    # --- the per-tick path ------------------------------------------------------------------------
    def _collect(self, time_s: float) -> None:
        """Read the verdict of the oldest sample in flight once it is due: if it is there (real
        time), or waiting for it (simulation lockstep). A verdict answers its sample and every
        one before it (the worker takes them in order; its alarm stays latched)."""
        if not self._in_flight:
            return
        oldest_seq, oldest_s = self._in_flight[0]
        if time_s + 1e-9 < oldest_s + self.latency_s:
            return
        if not self._open[0]:  # finalized at the interpreter's exit, never closed: the block is gone
            self._finalized(time_s)
            return
        verdict = self._answered(oldest_seq, self.timeout_s if self.simulation_lockstep else 0.0)
        if verdict is None:
            late = time_s - oldest_s > self.timeout_s or self.simulation_lockstep
            if self._dead_pipe or not self._process.is_alive():
                self._in_flight.clear()
                self._dead = "worker died"
                self._degrade(self._dead, time_s)
            elif late:
                self._drop_in_flight()
                self._restart_window()  # the dropped samples would be a hole in the worker's window
                self._settled = MonitorStatus.DEGRADED  # until a verdict comes again
                self._degrade(f"worker late: no answer {self.timeout_s:g} s after the sample", time_s)
            else:
                self.late_ticks += 1
            return
        while self._in_flight and self._in_flight[0][0] <= verdict.seq:
            self._in_flight.popleft()
        self.verdict_age_s = time_s - oldest_s  # how long the oldest sample it answers waited
        self.max_verdict_age_s = max(self.max_verdict_age_s, self.verdict_age_s)
        self.inferences += 1
        alarm = verdict.alarm
        count = verdict.degraded_count
        if count > self.worker_degraded:
            # The worker's reasons for what it refused, each counted here as the in-thread monitor
            # would count it (the last _REASONS of them; older ones, overwritten, by count only).
            readable = range(max(self.worker_degraded + 1, count - _REASONS + 1), count + 1)
            reasons = [_read_reason(self._reasons[n % _REASONS]) for n in readable]
            for reason in reasons:
                self.degraded[reason.split(":")[0]] += 1
            if (lost := readable.start - self.worker_degraded - 1) > 0:
                self.degraded["worker degraded (reason overwritten)"] += lost
            self.last_reason = reasons[-1]
            if alarm is not None and alarm.degraded and self.alarm is None:
                alarm = replace(alarm, reason=f"degraded: {reasons[0]}")  # the first raised it
        self.worker_degraded = count
        if alarm is not None and self.alarm is None:
            self.alarm = alarm
        current = verdict.seq > self._restart_seq  # a verdict on a window not restarted since
        if current:
            # What the good inputs until the next verdict settle to: DEGRADED while the worker's
            # last sample failed or its monitor latched an internal error, as in the thread.
            self._settled = verdict.between_samples
        if self.alarm is not None:
            self.status = MonitorStatus.ALARM
        elif verdict.status is MonitorStatus.DEGRADED:
            self.status = MonitorStatus.DEGRADED
        elif current:
            self.status = self._settled

    def _answered(self, seq: int, wait_s: float) -> Verdict | None:
        """The worker's verdict on sample ``seq`` or a later one, waiting up to ``wait_s`` if none
        is there yet (0: only look); None if none is. The bytes on the done pipe are drained
        first: reading them is also the memory barrier after which the result block is the
        worker's. The block is read between two looks at its number: a verdict being written
        meanwhile (the worker no longer waits for this thread) is not taken half-written."""
        deadline = time.perf_counter() + wait_s
        result = self._result
        while True:
            try:
                if os.read(self._done_fd, 64) == b"":
                    self._dead_pipe = True  # the pipe is closed: the worker is gone
                    return None
            except BlockingIOError:
                pass
            except OSError:
                self._dead_pipe = True
                return None
            first = result[0]
            if first >= seq:
                block = result.copy()
                if result[0] == first == block[0]:
                    return Verdict.read(block)
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                return None
            try:
                select.select([self._done_fd], [], [], min(remaining, 0.001))
            except OSError:
                return None

    def _finalized(self, time_s: float) -> None:
        """The finalizer ran (at the interpreter's exit) on a monitor still in use: closed."""
        self._in_flight.clear()
        self._dead = self._dead or "closed"
        self._degrade(self._dead, time_s)

    def _post(self, tick: Tick) -> None:
        if not self._open[0]:
            self._finalized(tick.time_s)
            return
        try:
            given: object = tick.state()
        except Exception as exc:  # the loop's state source failed: no sample this tick, never a raise
            self._refuse(f"state unavailable: {type(exc).__name__}: {exc}", tick.time_s)
            return
        if isinstance(given, Mapping):  # as the in-thread monitor takes one
            given = _given_state(given)
        if not isinstance(given, RobotState):  # a source off its contract: degraded, never an AttributeError
            self._refuse(given if isinstance(given, str) else _not_a_state(given), tick.time_s)
            return
        state = given
        watch = self._source_watch
        if (stale := watch.look(state, tick.time_s)) is not None:
            # The in-thread monitor's rule (HeldStateWatch): no sample, the grid slot taken, the
            # worker's window started again once (one request, not one a tick), DEGRADED until a
            # new state comes.
            self._grid.take(tick.time_s)
            if watch.began:
                self._restart_window()
            self._settled = MonitorStatus.DEGRADED
            self._degrade(stale, tick.time_s)
            return
        if watch.ended:  # a new state after held ones: its window starts now, as in the thread
            self._settled = MonitorStatus.WARMING_UP
            if self.alarm is None:
                self.status = MonitorStatus.WARMING_UP  # on this tick already, as the thread says
        q, v, w, tau = state.q, state.v, state.sole_wrenches, state.tau
        # Sizes and dtypes here (copied into the float64 block, booleans would arrive as 0/1
        # states); finiteness on the copy; the worker checks the rest as FallMonitor does.
        try:
            bad = state_arrays_problem(q, v, w, tau, self._nq, self._nv, finite=False)
        except (TypeError, ValueError) as exc:  # ragged lists: NumPy finds no shape
            bad = f"malformed field: {exc}"
        if bad is not None:
            self._refuse(bad, tick.time_s)
            return
        seq, nq, nv = self._seq + 1, self._nq, self._nv
        start = (seq % self._slots) * self._slot
        x = self._memory[start : start + self._slot]
        a, b = 2 + nq, 2 + nq + nv
        x[0] = -1.0  # the slot's number last: a worker still copying the one before sees the change
        x[1] = tick.time_s
        x[2:a] = q
        x[a:b] = v
        x[b : b + 12] = w.ravel() if isinstance(w, np.ndarray) else np.ravel(w)  # (2, 6), (12,), lists
        x[b + 12 :] = tau
        # A NaN or an infinity anywhere makes the sum so (one reduction, no temporary array); a
        # sum that overflowed on finite values is left to the worker's plausibility gate.
        if not math.isfinite(x[2:].sum()) and (bad := state_arrays_problem(q, v, w, tau, nq, nv)) is not None:
            # Refused here, as the in-thread monitor refuses it: the grid slot stays open for the
            # next tick's state (in the worker, the whole slot's sample would be lost).
            self._refuse(bad, tick.time_s)
            return
        if self._gate is not None and (implausible := self._gate.packed_reason(x[2:])) is not None:
            self._refuse(implausible, tick.time_s)  # the slot's number still -1: nothing posted
            return
        if (hole := self._refused.usable(tick.time_s)) is not None:
            self._restart_window()  # before the sample: the worker's new window starts with it
            self._degrade(hole, tick.time_s)
            if self.alarm is None:
                self.status = MonitorStatus.WARMING_UP
        self._seq = seq
        x[0] = seq
        self._send(_SAMPLE, seq)
        if self._dead is not None:
            self._degrade(self._dead, tick.time_s)
            return
        skipped = self._grid.take(tick.time_s)
        self._in_flight.append((seq, tick.time_s))
        self.samples += 1
        if self._hole_unexplained(skipped):  # as the thread degrades it
            self._degrade_missed(skipped, self.period_s, tick.time_s)

    def update(self, state: RobotState | Mapping[str, object], time_s: float | None = None) -> MonitorStatus:
        """Take one state outside a control loop, as :meth:`FallMonitor.update` does: a
        RobotState, or a dict with q, v, sole_wrenches, tau (and time_s); ``time_s`` [s]
        overrides its timestamp. The state is posted on the ticks that sample it and the verdict
        collected from ``latency_s`` after (waiting for it only with ``simulation_lockstep``);
        bad input is degraded, never raised. The latency and ``timeout_s`` run on the states'
        timestamps, not the wall clock: a replay faster than real time needs
        ``simulation_lockstep`` (without it the worker reads as late and verdicts drop)."""
        if isinstance(state, RobotState):
            stamp: object = state.time_s if time_s is None else time_s
            given: RobotState | str = state
        elif isinstance(state, Mapping):
            stamp = time_s if time_s is not None else state.get("time_s")
            given = _given_state(state, stamp is None)
        else:
            given = _not_a_state(state)
        if isinstance(given, str):
            return self._degrade(given, math.nan)
        if stamp is None:  # a RobotState stamped None, as the thread counts it
            return self._degrade("missing field: time_s", math.nan)
        if not is_number(stamp):
            return self._degrade(f"bad field time_s: {type(stamp).__name__}, not a number", math.nan)
        try:
            t = float(stamp)
        except OverflowError:  # an integer past a float's range
            return self._degrade("bad field time_s: past a float's range", math.nan)
        self._serve_tick(Tick(t, given.q, given.v, _NO_COMMAND, lambda: given))
        return self.status

    def _refuse(self, reason: str, time_s: float) -> None:
        """A due state refused: degraded, and counted toward a hole in the window (RefusedStateWatch)."""
        self._refused.refused(time_s)
        self._degrade(reason, time_s)

    def wants_state(self, time_s: float) -> bool:
        """Whether a tick at ``time_s`` will post a state (the loop builds it then)."""
        next_s = self._grid.next_s  # SampleGrid.due, inlined: this runs every tick
        return (
            self.alarm is None
            and (next_s is None or time_s + 1e-9 >= next_s)
            and self._dead is None
            and len(self._in_flight) < self._slots - 1
        )

    def _serve_tick(self, tick: Tick) -> None:
        """Plugin work: judge the tick's time, collect verdicts when they are due, post the state
        on sampling ticks."""
        t = tick.time_s
        if self._dead is not None:
            self._degrade(self._dead, t)
            return
        if not math.isfinite(t):
            self._degrade("bad field time_s: not finite", t)
            return
        last = self._last_time_s
        if last is not None and not t > last:
            if t == last:  # a tick stamped twice: skipped, not bad input
                self.repeated += 1
            elif self._behind_clock(t, last):
                # The clock was set back: the samples in flight were taken before it and are
                # still classified (the worker reads them before the restart, as the thread
                # classifies a pending window), their verdicts due one latency after this tick
                # in the new clock; the sampling and the worker's window start again from the
                # next tick. Dropping them raced the worker: whether it had read the last one
                # decided whether an alarm on it came, even in lockstep.
                self._in_flight = deque((seq, t) for seq, _ in self._in_flight)
                self._restart_window()
                self._last_time_s = t
            return
        if self._behind:
            self._behind = 0
        if self.status is _DEGRADED:  # a good input after a bad one, as in the thread
            self.status = MonitorStatus.ALARM if self.alarm is not None else self._settled
        if last is not None and t - last > self.config.max_gap_s:
            # Stale: the window no longer describes one continuous motion (the verdicts on the
            # samples before the gap still come).
            self._restart_window()
            self._degrade(f"stale input: gap of {t - last:.3f} s", t)
            if self.alarm is None:
                self.status = MonitorStatus.WARMING_UP  # this input starts the new window, as in the thread
        self._last_time_s = t
        self._collect(t)
        if self.wants_state(t):
            self._post(tick)


def _not_a_state(state: object) -> str:
    return f"malformed field: state is a {type(state).__name__}, not a RobotState or a dict"


def _given_state(state: Mapping[str, object], stamp_missing: bool = False) -> RobotState | str:
    """A dict state as a RobotState (its time left out: the tick's or the caller's stamps it),
    or the reason it is none."""
    missing = [k for k in ("q", "v", "sole_wrenches", "tau") if k not in state]
    if stamp_missing:
        missing.append("time_s")
    if missing:
        return f"missing field: {', '.join(missing)}"
    return RobotState(
        math.nan,
        state["q"],  # type: ignore[arg-type]
        state["v"],  # type: ignore[arg-type]
        state["sole_wrenches"],  # type: ignore[arg-type]
        state["tau"],  # type: ignore[arg-type]
        held_mark(state),
    )

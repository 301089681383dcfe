"""The fall monitor in a worker process: for control loops with a tight per-tick budget.

:class:`ProcessMonitor` is a loop plugin like :class:`~safety_monitor.runtime.monitor.FallMonitor`, whose
work (features, classifier, lead time) runs in a spawned process. On a sampling tick the control
thread copies the state into shared memory and sends the worker one byte; from the first tick at
least ``latency_s`` after the sample on, each tick looks (without waiting) whether the verdict is
there and takes it when it is: a late worker gives a late verdict, its age reported
(``verdict_age_s``, ``max_verdict_age_s``, ``late_ticks``), and one later than ``timeout_s`` makes
the status DEGRADED; the control thread is never held. No new sample is posted while one is
pending. ``simulation_lockstep=True`` instead waits on the due tick for the verdict (up to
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

A worker that dies, answers late or cannot start makes the status DEGRADED with a counted reason,
never an exception in the loop; ``MonitorConfig.degraded_policy="alarm"`` turns that into an alarm.
Call :meth:`close` (or use it as a context manager) to stop the worker and free the memory.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import select
import time
from dataclasses import asdict
from multiprocessing import shared_memory
from multiprocessing.connection import Connection
from pathlib import Path
from types import TracebackType

import numpy as np

from controller.plugins import Tick
from models.plausibility import state_arrays_problem
from robots import load_spec
from robots.errors import InvalidConfigError
from robots.pinocchio_model import build_pinocchio_model
from robots.spec import RobotSpec
from safety_monitor.runtime.monitor import FallMonitor, SampleGrid, monitor_threshold
from safety_monitor.runtime.predictor_files import load_predictor_and_digest
from safety_monitor.runtime.verdict import FallAlarm, MonitorConfig, MonitorFrontEnd, MonitorStatus, Verdict

_RESULT = Verdict.SIZE


def _layout(nq: int, nv: int) -> tuple[int, int]:
    """(floats per input slot, total floats): two input slots, the result block, the request's
    sequence number."""
    slot = 1 + nq + nv + 12 + (nv - 6)
    return slot, 2 * slot + _RESULT + 1


def _serve(
    model: str,
    digest: str,
    robot: str,
    config: dict[str, object],
    shm_name: str,
    request: Connection,
    done: Connection,
    poll_s: float,
) -> None:
    """The worker: a FallMonitor fed from shared memory. The pipes carry one byte per sample
    each way (raw reads and writes: no framing, and each is a memory barrier between the two
    processes); a byte 0 on the request pipe means quit. With ``poll_s`` > 0 the worker looks at
    the request pipe every ``poll_s`` instead of sleeping in a read, so that the control thread's
    write does not have to wake it. The model's files must hash to ``digest``, the bytes the
    parent loaded: else the worker answers "m" and stops (files replaced in between)."""
    shm = shared_memory.SharedMemory(name=shm_name)
    request_fd, done_fd = request.fileno(), done.fileno()
    if poll_s > 0:
        os.set_blocking(request_fd, False)
    try:
        predictor, seen = load_predictor_and_digest(model, robot)
        if seen != digest:
            os.write(done_fd, b"m")
            return
        monitor = FallMonitor(predictor, load_spec(robot), MonitorConfig(**config))  # type: ignore[arg-type]
        nq, nv = monitor.nq, monitor.nv
        slot, total = _layout(nq, nv)
        memory = np.ndarray((total,), dtype=np.float64, buffer=shm.buf)
        result = memory[2 * slot : 2 * slot + _RESULT]
        os.write(done_fd, b"r")
        while True:
            try:
                message = os.read(request_fd, 1)
            except BlockingIOError:  # nothing posted yet (polling only)
                time.sleep(poll_s)
                continue
            if message in (b"", b"\x00"):
                break
            seq = int(memory[2 * slot + _RESULT])  # the request's sequence number
            x = memory[(seq % 2) * slot : (seq % 2 + 1) * slot].copy()
            a, b = 1 + nq, 1 + nq + nv
            state = {"q": x[1:a], "v": x[a:b], "sole_wrenches": x[b : b + 12], "tau": x[b + 12 :]}
            status = monitor.update(state, float(x[0]))
            Verdict(seq, status, monitor.alarm, sum(monitor.degraded.values())).write(result)
            os.write(done_fd, b"d")
    except (EOFError, OSError, KeyboardInterrupt):
        pass
    finally:
        shm.close()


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
        super().__init__(config)
        # Another robot's model: refused here, not in the worker; the worker loads the same bytes.
        trained, digest = load_predictor_and_digest(model, robot=spec.name)
        # A rate asked of a model without a curve: likewise. The worker's monitor alarms at this.
        self.threshold = monitor_threshold(trained, self.config)
        self.period_s = 1.0 / trained.sample_rate_hz
        if not 0 < latency_s < self.period_s:
            raise InvalidConfigError(f"latency_s must be in (0, {self.period_s:g}) s", "latency_s")
        if not timeout_s > 0:
            raise InvalidConfigError("timeout_s must be positive", "timeout_s")
        if not 0 <= worker_poll_s < latency_s:
            raise InvalidConfigError(f"worker_poll_s must be in [0, latency_s = {latency_s:g}) s", "worker_poll_s")
        self.latency_s, self.timeout_s = latency_s, timeout_s
        self.simulation_lockstep = simulation_lockstep
        pin_model = build_pinocchio_model(spec)
        self._nq, self._nv = int(pin_model.nq), int(pin_model.nv)
        self._slot, total = _layout(self._nq, self._nv)
        self._shm = shared_memory.SharedMemory(create=True, size=8 * total)
        self._memory = np.ndarray((total,), dtype=np.float64, buffer=self._shm.buf)
        self._result = self._memory[2 * self._slot : 2 * self._slot + _RESULT]
        self._request_seq = self._memory[2 * self._slot + _RESULT :]
        context = multiprocessing.get_context("spawn")
        request_read, self._request = context.Pipe(duplex=False)
        self._done, done_write = context.Pipe(duplex=False)
        self._process = context.Process(
            target=_serve,
            args=(
                str(model),
                digest,
                spec.name,
                asdict(self.config),
                self._shm.name,
                request_read,
                done_write,
                0.0 if simulation_lockstep else worker_poll_s,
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
        started = self._wait_byte(start_timeout_s)
        if started == b"m":
            self._dead = "worker failed to start: the model's files changed after the monitor loaded them"
        elif started != b"r":
            self._dead = "worker failed to start"
        os.set_blocking(self._done_fd, False)
        self.reset()

    def _wait_byte(self, timeout_s: float) -> bytes:
        """One byte from the worker, waiting up to ``timeout_s``; b"" on timeout or a closed pipe."""
        try:
            readable, _, _ = select.select([self._done_fd], [], [], timeout_s)
            return os.read(self._done_fd, 1) if readable else b""
        except (BlockingIOError, OSError):
            return b""

    # --- lifecycle ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Clear the latched alarm and the local clock (the worker restarts its window on the
        next sample through its own stale-gap rule if time jumped; a fresh worker for a fresh
        episode is cleaner: make a new ProcessMonitor)."""
        self.alarm: FallAlarm | None = None
        self.status = MonitorStatus.DEGRADED if self._dead else MonitorStatus.WARMING_UP
        self.samples = 0
        self.inferences = 0  # verdicts collected
        self.worker_degraded = 0
        self.verdict_age_s: float | None = None  # sample to collection, of the last verdict [s]
        self.max_verdict_age_s = 0.0
        self.late_ticks = 0  # ticks that found a due verdict not there yet (real-time mode)
        self._seq = 0
        self._pending: tuple[int, float] | None = None
        self._last_time_s: float | None = None
        self._grid = SampleGrid(self.period_s)

    def close(self) -> None:
        """Stop the worker and free the shared memory (idempotent)."""
        if self._process.is_alive():
            with contextlib.suppress(BrokenPipeError, OSError):
                os.write(self._request_fd, b"\x00")
            self._process.join(2.0)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(2.0)
        self._request.close()
        self._done.close()
        with contextlib.suppress(FileNotFoundError):
            self._shm.close()
            self._shm.unlink()
        self._dead = self._dead or "closed"

    def __enter__(self) -> ProcessMonitor:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()

    # --- the per-tick path ------------------------------------------------------------------------
    def _collect(self, time_s: float) -> None:
        """Read the verdict of the pending sample once it is due: if it is there (real time), or
        waiting for it (simulation lockstep)."""
        pending = self._pending
        if pending is None or time_s + 1e-9 < pending[1] + self.latency_s:
            return
        answered = self._answered(pending[0], self.timeout_s if self.simulation_lockstep else 0.0)
        if not answered:
            late = time_s - pending[1] > self.timeout_s or self.simulation_lockstep
            if self._dead_pipe or not self._process.is_alive():
                self._pending = None
                self._dead = "worker died"
                self._degrade(self._dead, time_s)
            elif late:
                self._pending = None
                self._degrade(f"worker late: no answer {self.timeout_s:g} s after the sample", time_s)
            else:
                self.late_ticks += 1
            return
        self._pending = None
        self.verdict_age_s = time_s - pending[1]
        self.max_verdict_age_s = max(self.max_verdict_age_s, self.verdict_age_s)
        verdict = Verdict.read(self._result)
        self.inferences += 1
        self.status = verdict.status
        self.worker_degraded = verdict.degraded_count
        if verdict.alarm is not None and self.alarm is None:
            self.alarm = verdict.alarm
        if self.alarm is not None:
            self.status = MonitorStatus.ALARM

    def _answered(self, seq: int, wait_s: float) -> bool:
        """Whether the worker has answered sample ``seq``, waiting up to ``wait_s`` if not yet
        (0: only look). The bytes on the done pipe are drained first: reading them is also the
        memory barrier after which the result block is the worker's."""
        deadline = time.perf_counter() + wait_s
        while True:
            try:
                if os.read(self._done_fd, 64) == b"":
                    self._dead_pipe = True  # the pipe is closed: the worker is gone
                    return False
            except BlockingIOError:
                pass
            except OSError:
                self._dead_pipe = True
                return False
            if int(self._result[0]) == seq:
                return True
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                return False
            try:
                select.select([self._done_fd], [], [], remaining)
            except OSError:
                return False

    def _post(self, tick: Tick) -> None:
        state = tick.state()
        q, v, w, tau = state.q, state.v, state.sole_wrenches, state.tau
        # Sizes and dtypes here (copied into the float64 block, booleans would arrive as 0/1
        # states); the worker checks the rest as FallMonitor does.
        if (bad := state_arrays_problem(q, v, w, tau, self._nq, self._nv, finite=False)) is not None:
            self._degrade(bad, tick.time_s)
            return
        self._seq += 1
        seq, nq, nv = self._seq, self._nq, self._nv
        x = self._memory[(seq % 2) * self._slot : (seq % 2 + 1) * self._slot]
        a, b = 1 + nq, 1 + nq + nv
        x[0] = tick.time_s
        x[1:a] = q
        x[a:b] = v
        x[b : b + 12] = w.ravel()
        x[b + 12 :] = tau
        self._request_seq[0] = seq
        try:
            os.write(self._request_fd, b"\x01")
        except OSError:
            self._dead = "worker died"
            self._degrade(self._dead, tick.time_s)
            return
        self._grid.take(tick.time_s)
        self._pending = (seq, tick.time_s)
        self.samples += 1

    def wants_state(self, time_s: float) -> bool:
        """Whether a tick at ``time_s`` will post a state (the loop builds it then)."""
        return self.alarm is None and self._pending is None and self._dead is None and self._grid.due(time_s)

    def _serve_tick(self, tick: Tick) -> None:
        """Plugin work: post the state on sampling ticks, collect verdicts when they are due."""
        t = tick.time_s
        if self._dead is not None:
            self._degrade(self._dead, t)
        elif self._last_time_s is not None and not t > self._last_time_s:
            self._degrade("non-monotonic timestamp", t)
        else:
            self._last_time_s = t
            self._collect(t)
            if self.wants_state(t):
                self._post(tick)

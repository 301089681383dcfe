"""The host's own tail: one fixed workload timed over and over, p50 / p99.

Run: python benchmarks/host_noise.py [--count 4000] [--work-us 170]

The same NumPy and Python work (a few small matrix products and a scalar loop, sized to about a
controller tick) repeated with a busy gap between repetitions, as a control loop's plant step
would leave one. Nothing in it varies: its p99 / p50 is what the machine does to a constant
workload (other tenants, frequency, caches, interrupts). Then the same under ``SCHED_FIFO`` on
one pinned CPU, where the process may set that (root or CAP_SYS_NICE on Linux).
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import numpy as np
from script_errors import positive_float, positive_int, run_main

from robots.errors import SafetyMonitorError


def _workload(a: np.ndarray, loops: int) -> float:
    x = a
    for _ in range(6):
        x = x @ a
        x /= np.abs(x).max()
    total = 0.0
    for i in range(loops):
        total += i * 0.5
    return total + float(x[0, 0])


def _measure(count: int, loops: int) -> np.ndarray:
    a = np.random.default_rng(0).standard_normal((60, 60))
    for _ in range(200):
        _workload(a, loops)
    times = np.empty(count)
    for k in range(count):
        t = time.perf_counter()
        _workload(a, loops)
        times[k] = time.perf_counter() - t
        gap = time.perf_counter()
        while time.perf_counter() - gap < 100e-6:  # the plant's step between two ticks
            pass
    return times * 1e6


def _report(name: str, times: np.ndarray) -> None:
    p50, p90, p99 = np.percentile(times, [50, 90, 99])
    print(f"  {name:<34} p50 {p50:7.1f} us   p90 {p90:7.1f} us   p99 {p99:7.1f} us   p99/p50 {p99 / p50:4.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=positive_int, default=4000)
    parser.add_argument("--work-us", type=positive_float, default=170.0, help="the workload's length to aim at [us]")
    args = parser.parse_args()
    gc.disable()
    # The matrix products cost the same whatever the loop: time them alone, then the loop's share
    # per pass, and size the loop to what is left of the aim (scaling the loop to the whole
    # workload's time missed a 50 us aim by 2.4x and a 500 us one by 0.6x).
    fixed = float(np.median(_measure(200, 0)))
    per_loop = (float(np.median(_measure(200, 2000))) - fixed) / 2000
    if not args.work_us > fixed:
        raise SafetyMonitorError(
            f"--work-us {args.work_us:g} is under the workload's fixed part ({fixed:.0f} us on this host)", "work_us"
        )
    loops = max(1, round((args.work_us - fixed) / max(per_loop, 1e-6)))
    achieved = float(np.median(_measure(200, loops)))
    print(
        f"a fixed workload aimed at {args.work_us:.0f} us ({achieved:.0f} us at the median when sized), "
        f"{args.count} times, a 100 us gap between"
    )
    _report("plain", _measure(args.count, loops))
    try:
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
    except (OSError, AttributeError) as exc:
        print(f"  SCHED_FIFO on one CPU: not permitted here ({exc})")
        return
    _report("SCHED_FIFO, one pinned CPU", _measure(args.count, loops))


if __name__ == "__main__":
    run_main(main)

"""10^5 malformed states into the fall monitor: exceptions, alarms and what each input costs.

Run: python benchmarks/malformed_inputs.py [--count 100000] [--seed 0]

A monitor with a full window of a standing Talos (states of a short simulation) is fed, one at a
time, a malformed copy of a good state (14 kinds drawn with a seeded generator: NaN, inf, absurd
finite values, booleans, integers, complex numbers, strings, None, short, long and 2-D arrays, a
sole pulling the ground with several robots' weight, a broken quaternion, a bad timestamp) and,
after each, the good state again. Counted: exceptions out of ``update`` (the target: 0), alarms
under the ``hold`` policy (0), malformed inputs not reported DEGRADED, good ones after a
malformed one not OK, and the time per malformed input.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np
from script_errors import non_negative_int, positive_int, run_main

from robots import TALOS
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.monitor import FallMonitor, MonitorStatus
from safety_monitor.testing import standing_states

KINDS = (
    "nan", "inf", "huge", "bool", "int", "complex", "text", "none", "short", "long", "matrix", "pull", "quat", "time",
)  # fmt: skip
FIELDS = ("q", "v", "sole_wrenches", "tau")


def corrupt(rng: np.random.Generator, good: dict[str, object], kind: str) -> dict[str, object]:
    field = FIELDS[int(rng.integers(len(FIELDS)))]
    value = np.array(good[field], dtype=float)
    flat = value.reshape(-1)
    k = int(rng.integers(flat.size))
    out: object = value
    if kind == "nan":
        flat[k] = np.nan
    elif kind == "inf":
        flat[k] = np.inf if rng.random() < 0.5 else -np.inf
    elif kind == "huge":
        flat[k] = 10.0 ** rng.uniform(5, 308) * (1 if rng.random() < 0.5 else -1)
    elif kind == "bool":
        out = rng.random(value.shape) < 0.5
    elif kind == "int":
        out = np.rint(value).astype(np.int64)
    elif kind == "complex":
        out = value.astype(complex) + 1j
    elif kind == "text":
        out = np.array(["x"] * flat.size, dtype=object)
    elif kind == "none":
        out = None
    elif kind == "short":
        out = flat[: int(rng.integers(flat.size))]
    elif kind == "long":
        out = np.concatenate([flat, np.zeros(int(rng.integers(1, 6)))])
    elif kind == "matrix":
        out = np.tile(flat, (2, 1))
    elif kind == "pull":
        field, out = "sole_wrenches", np.array(good["sole_wrenches"], dtype=float).reshape(2, 6)
        out[int(rng.integers(2)), 2] = -rng.uniform(3.0, 1e4) * 9.81 * 90.0  # type: ignore[index]
    elif kind == "quat":
        field, out = "q", np.array(good["q"], dtype=float)
        out[3:7] *= rng.choice([0.0, 0.5, 2.0, -3.0])  # type: ignore[index]
    elif kind == "time":
        return good | {"time_s": [np.nan, np.inf, "1", None, -5.0][int(rng.integers(5))]}
    return good | {field: out}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=positive_int, default=100_000)
    parser.add_argument("--seed", type=non_negative_int, default=0)
    args = parser.parse_args()
    states = standing_states(TALOS)
    monitor = FallMonitor(pretrained_dir("talos"), TALOS)
    t = 0.0
    for s in states[:12]:
        monitor.update({"q": s.q, "v": s.v, "sole_wrenches": s.sole_wrenches, "tau": s.tau}, t)
        t += 0.025
    assert monitor.status is MonitorStatus.OK
    good = {"q": states[12].q, "v": states[12].v, "sole_wrenches": states[12].sole_wrenches, "tau": states[12].tau}
    rng = np.random.default_rng(args.seed)
    exceptions, not_degraded, not_ok, reasons = 0, 0, 0, Counter[str]()
    times = []
    for _ in range(args.count):
        kind = KINDS[int(rng.integers(len(KINDS)))]
        bad = corrupt(rng, good, kind)
        start = time.perf_counter()
        try:
            status = monitor.update(bad, t if kind != "time" else None)
        except Exception:
            exceptions += 1
            status = None
        times.append(time.perf_counter() - start)
        not_degraded += status is not MonitorStatus.DEGRADED
        reasons[(monitor.last_reason or "").split(":")[0]] += 1
        t += 0.025
        not_ok += monitor.update(good, t) is not MonitorStatus.OK
        t += 0.025
    us = np.array(times) * 1e6
    print(f"{args.count} malformed inputs ({len(KINDS)} kinds, seed {args.seed}), each followed by the good state")
    print(f"  exceptions out of update      {exceptions}")
    print(f"  alarms (hold policy)          {0 if monitor.alarm is None else 1} (latched: any one stays)")
    print(f"  malformed not DEGRADED        {not_degraded}")
    print(f"  good after malformed not OK   {not_ok}")
    print(f"  per malformed input           p50 {np.percentile(us, 50):.1f} us   p99 {np.percentile(us, 99):.1f} us")
    print("  reasons: " + ", ".join(f"{k} {v}" for k, v in reasons.most_common()))


if __name__ == "__main__":
    run_main(main)

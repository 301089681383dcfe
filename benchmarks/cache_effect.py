"""What the control loop does to the monitor's cost: each stage of a sample timed warm and cold.

Run: python benchmarks/cache_effect.py [--model DIR] [--count 1000]

In the loop a sample's stages run once every 25 control ticks (40 Hz in 1 kHz), and between two
samples the controller's QPs and the plant's steps refill the caches with their own code and data.
This times each stage of the in-thread monitor (the features of the body, the contact point, the
capture point's margin, the classifier) on the same sampled states:

- warm: the stage run back to back, as a micro-benchmark would;
- after one controller tick, after 25 controller ticks (what the loop does between samples);
- after reading twice the host's last-level cache of memory (caches refilled with data that is not
  the monitor's; until 2026-12-24 a fixed 8 MB, which a 32 MB L3 kept the monitor's beside).

The gap between the warm and the cold figures is the share of a sampling tick that no
rewrite of the stage's arithmetic removes: it is the cost of the stage's code and data coming
back from memory.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from script_errors import positive_int, run_main

from controller.gains import gains_for
from controller.standing_qp import StandingQP
from models.feature_extractor import FeatureExtractor
from robots import load_spec
from robots.pinocchio_model import standing_configuration
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.monitor import FallMonitor
from safety_monitor.runtime.predictor_files import load_predictor


def _time(stage: Callable[[], object], before: Callable[[], object], count: int) -> tuple[float, float]:
    times = []
    for _ in range(count):
        before()
        t = time.perf_counter()
        stage()
        times.append(time.perf_counter() - t)
    p50, p99 = np.percentile(np.array(times) * 1e6, [50, 99])
    return float(p50), float(p99)


def _last_level_cache_mb() -> float:
    """The largest CPU cache this host reports (Linux sysfs) [MB]; 32 where it reports none."""
    sizes = []
    for entry in Path("/sys/devices/system/cpu/cpu0/cache").glob("index*/size"):
        text = entry.read_text().strip()
        if text.endswith("K") and text[:-1].isdigit():
            sizes.append(int(text[:-1]) / 1024)
        elif text.endswith("M") and text[:-1].isdigit():
            sizes.append(float(text[:-1]))
    return max(sizes, default=32.0)


MANY_TICKS = "after 25 controller ticks"  # the condition timed a fifth as many times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", default=str(pretrained_dir("talos")))
    parser.add_argument("--count", type=positive_int, default=1000, help="timings per stage and condition")
    args = parser.parse_args()
    if (robot := load_predictor(args.model).robot) != "talos":  # the stages run on Talos's standing state
        parser.error(f"--model: trained for {robot!r}; this benchmark times Talos's monitor")
    spec = load_spec("talos")
    controller = StandingQP(spec, gains_for(spec.name))
    q = standing_configuration(spec, controller.model)
    controller.reset(q)
    rng = np.random.default_rng(0)
    v = 0.05 * rng.standard_normal(controller.nv)
    tau = rng.standard_normal(controller.nj)
    wrenches = np.array([[2.0, -1.0, 430.0, 3.0, -4.0, 0.5], [1.0, 1.5, 450.0, -2.0, 5.0, -0.3]])
    extractor = FeatureExtractor(spec)
    out = np.zeros(extractor.size)
    geometry = extractor.body(q, v, tau, out)
    corners = extractor.contact(geometry, wrenches, out)
    monitor = FallMonitor(args.model, spec)
    window = monitor._buffer[: monitor.model.window]  # a window's worth of features, any values
    x_clf = np.ascontiguousarray(window[:, : monitor.model.classifier_config.features])
    stages: dict[str, Callable[[], object]] = {
        "body features (Pinocchio CoM, frames)": lambda: extractor.body(q, v, tau, out),
        "contact point": lambda: extractor.contact(geometry, wrenches, out),
        "capture point's margin (hull, distance)": lambda: extractor.margin(corners, out),
        "classifier (NumPy CNN)": lambda: monitor._classifier.one(x_clf),
    }
    cache_mb = _last_level_cache_mb()
    memory = np.ones(int(2 * cache_mb * 2**20) // 8)
    evict = f"after reading {2 * cache_mb:g} MB"
    conditions: dict[str, Callable[[], object]] = {
        "warm (back to back)": lambda: None,
        "after 1 controller tick": lambda: controller.compute(q, v),
        MANY_TICKS: lambda: [controller.compute(q, v) for _ in range(25)],
        evict: memory.sum,
    }
    fewer = max(args.count // 5, 50)  # 25 controller ticks before each timing: a fifth as many
    print(
        f"talos, the in-thread monitor's stages, {args.count} timings each ({fewer} after 25 controller "
        f"ticks) (p50 / p99 [us]); the host's last-level cache {cache_mb:g} MB"
    )
    header = "".join(f"{name:>28}" for name in conditions)
    print(f"{'stage':<42}{header}")
    for name, stage in stages.items():
        cells = []
        for condition_name, before in conditions.items():
            count = fewer if condition_name == MANY_TICKS else args.count  # not by a "25" in a label
            p50, p99 = _time(stage, before, count)
            cells.append(f"{p50:>12.1f} / {p99:>7.1f}{'':>6}")
        print(f"{name:<42}{''.join(cells)}")


if __name__ == "__main__":
    run_main(main)

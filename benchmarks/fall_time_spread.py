"""How precisely the state decides the fall time: the lead-time labels' own noise.

    python benchmarks/fall_time_spread.py --data data/talos-omni-test [--falls 40] [--workers 2]

The lead-time regressor is scored against the fall time each episode recorded. If the
simulation's fall time were not a function of the state (contacts that switch, a solver that
stops at its tolerance), a kick far below anything a sensor reads would move it, and no predictor
could be scored below that spread. For each of ``--falls`` falls of a data set's nominal
episodes (drawn with ``--seed``), the episode is drawn again from its seed and the set's own
protocol (``meta/info.json``) and run:

- once as it was: the fall time must be the recorded one to the control tick (determinism);
- then ``--repeats`` times with a kick at ``--before`` seconds before the recorded fall: every
  generalised velocity (qvel) moved by ``size`` times a standard normal draw, for each ``--sizes``.
  Repeat k draws its directions from seed k, the same for every fall, time and size: a larger
  kick is a smaller one scaled, so the sizes compare the same directions.

Sets made on the true state only (an estimated-state set's episodes ran on an estimator this
script does not build: refused).

It prints, per (time before the fall, kick size), the largest change of the fall time over the
repeats of each fall: p50 / p90 / max over the falls, and how many moved by over 0.05 s (the
regressor's target) or no longer fell. No timing: any machine gives the same figures.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from script_errors import non_negative_int, positive_float, positive_int, run_main

from controller.loop import ControlLoop
from robots import load_spec
from robots.errors import InvalidConfigError
from robots.scene import build_scene
from safety_monitor.data.dataset import load_dataset
from safety_monitor.data.protocol import FaultProtocol, draw_episode
from safety_monitor.data.runner import RunRules, run_pushes
from safety_monitor.workers import worker_pool

TARGET_S = 0.05  # the lead-time regressor's max error target


@dataclass(frozen=True)
class Kick:
    """A kick to every generalised velocity, ``before_s`` before the recorded fall."""

    before_s: float
    size: float  # [m/s, rad/s]: the standard deviation of the added velocity
    seed: int


def fall_time_s(protocol: FaultProtocol, meta: dict[str, object], kick: Kick | None) -> float | None:
    """The episode of ``meta`` run again (with ``kick``); its fall time [s], None if it stood."""
    episode = draw_episode(
        protocol,
        str(meta["fault_type"]),
        int(meta["episode_index"]),  # type: ignore[call-overload]
        int(meta["seed"]),  # type: ignore[call-overload]
        str(meta["domain"]),
        str(meta["state"]),
    )
    spec = load_spec(protocol.robot)
    rng = np.random.default_rng(None if kick is None else kick.seed)
    at = None if kick is None else float(meta["fall_time_s"]) - kick.before_s  # type: ignore[arg-type]
    kicked: list[float] = []

    def on_plant_step(loop: ControlLoop) -> None:
        if at is not None and kick is not None and not kicked and loop.data.time >= at:
            loop.data.qvel[:] += kick.size * rng.standard_normal(loop.data.qvel.shape)
            kicked.append(float(loop.data.time))

    run = run_pushes(
        spec,
        (episode.warmup, *episode.faults),
        default_body=protocol.body,
        rules=RunRules(protocol.settle_s, protocol.after_fall_s, protocol.undecided_s),
        sole_release=protocol.sole_release,
        scene=build_scene(spec),
        on_plant_step=on_plant_step,
    )
    return run.fall_time_s


def one_fall(protocol: FaultProtocol, meta: dict[str, object], kicks: list[Kick]) -> dict[str, object]:
    """The fall of ``meta`` as recorded, run again, and under each kick."""
    return {
        "episode_index": meta["episode_index"],
        "fault_type": meta["fault_type"],
        "recorded_s": meta["fall_time_s"],
        "rerun_s": fall_time_s(protocol, meta, None),
        "kicked_s": [[k.before_s, k.size, k.seed, fall_time_s(protocol, meta, k)] for k in kicks],
    }


def summary_lines(rows: list[dict[str, object]], befores: list[float], sizes: list[float]) -> list[str]:
    """The printed table: per (time before, size), the per-fall largest change of the fall time."""
    same = sum(abs(float(r["rerun_s"]) - float(r["recorded_s"])) < 1e-9 for r in rows if r["rerun_s"] is not None)  # type: ignore[arg-type]
    lines = [
        f"{len(rows)} falls; run again without a kick, the recorded fall time in {same}",
        "",
        "| kick before the fall [s] | kick size [m/s, rad/s] | largest change per fall, p50 / p90 / max [ms] "
        f"| moved over {TARGET_S:g} s | stood |",
        "| --- | --- | --- | --- | --- |",
    ]
    for before in befores:
        for size in sizes:
            changes, stood = [], 0
            for r in rows:
                times = [t for b, s, _, t in r["kicked_s"] if b == before and s == size]  # type: ignore[attr-defined]
                if any(t is None for t in times):
                    stood += 1
                    continue
                changes.append(max(abs(t - float(r["recorded_s"])) for t in times))  # type: ignore[arg-type]
            d = np.array(changes) * 1e3
            figures = f"{np.median(d):.0f} / {np.percentile(d, 90):.0f} / {d.max():.0f}" if len(d) else "-"
            over = int((d > TARGET_S * 1e3 + 1e-6).sum())  # a change of exactly 0.05 s is not over
            lines.append(f"| {before:g} | {size:g} | {figures} | {over} | {stood} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a data set (its nominal falls are rerun)")
    parser.add_argument("--falls", type=positive_int, default=40, help="how many falls, drawn with --seed")
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="the draw of the falls (the kicks' are fixed, see above)"
    )
    parser.add_argument("--before", type=positive_float, nargs="+", default=[1.0, 0.5], help="[s] before the fall")
    parser.add_argument("--sizes", type=positive_float, nargs="+", default=[1e-6, 1e-4], help="kick sizes [m/s, rad/s]")
    parser.add_argument("--repeats", type=positive_int, default=3, help="kicks of each size and time per fall")
    parser.add_argument("--workers", type=positive_int, default=2)
    parser.add_argument("--json", type=Path, help="write each fall's times to this JSON-lines file")
    args = parser.parse_args()
    dataset = load_dataset(args.data)
    protocol = FaultProtocol(**{"sole_release": False, **dataset.info["protocol"]})  # type: ignore[arg-type, dict-item]
    if dataset.info.get("state", "true") != "true":  # its episodes ran on an estimator this script does not build
        raise InvalidConfigError(
            f"{args.data} was made on the estimated state; this script reruns sets made on the true state", "data"
        )
    falls = [m for m in dataset.episodes if m["fell"] and m["domain"] == "nominal" and m["state"] == "true"]
    if not falls:
        raise InvalidConfigError(f"{args.data} has no nominal episode on the true state that fell", "data")
    rng = np.random.default_rng(args.seed)
    picked = [falls[i] for i in sorted(rng.choice(len(falls), size=min(args.falls, len(falls)), replace=False))]
    kicks = [Kick(b, s, k) for b in args.before for s in args.sizes for k in range(args.repeats)]
    rows: list[dict[str, object]] = []
    with worker_pool(args.workers) as pool:
        futures = [pool.submit(one_fall, protocol, meta, kicks) for meta in picked]
        for future in as_completed(futures):
            rows.append(future.result())
    rows.sort(key=lambda r: int(r["episode_index"]))  # type: ignore[call-overload]
    if args.json is not None:
        args.json.write_text("".join(json.dumps(r) + "\n" for r in rows))
    print(f"{args.data} ({protocol.robot}), falls drawn with seed {args.seed}")
    print("\n".join(summary_lines(rows, args.before, args.sizes)))


if __name__ == "__main__":
    run_main(main)

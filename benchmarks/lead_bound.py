"""How much lead a test set leaves a monitor that must not alarm on a push the robot survives.

    python benchmarks/lead_bound.py --model safety_monitor/pretrained/g1 --data data/g1-omni-test [--json]

For each fall, the earliest time at which any causal predictor could know it is a fall without
also alarming on a trajectory of the same protocol that the robot survives ("decided"), from the
data set's own protocol (meta/info.json) and the fall's deciding fault (the last one):

- abrupt: the onset. Every abrupt push lasts the protocol's 0.075 s, so its size shows from its
  first sample on, and a monitor could in principle tell a 1.05x push from a 0.95x one at once.
- incipient: the time the ramp reaches the incipient threshold of the pushed link at that
  azimuth. Before it the trajectory is, sample for sample, that of a protocol push whose plateau
  is the force reached so far, which the robot survives (under the threshold by definition).

The bound on the lead is the fall time minus that time. Beside it, per deciding fault type, the
model's classifier (at its threshold, windows from the fault onset as Table I) and the
capture-point rule: mean lead, and how long after the decided time they alarm. The bound is an
upper bound for the protocol's pushes only: it takes the thresholds as exact (a push of 1.01x
falls, one of 0.99x stands) and grants a perfect reading of the force. No timing: any machine
gives the same figures.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
from alarm_race import cnn_alarms  # the classifier's first alarms, as Table I
from script_errors import run_main

from models.features import FEATURE_SETS
from safety_monitor.data.dataset import Dataset, load_dataset
from safety_monitor.data.protocol import FaultProtocol
from safety_monitor.learning.baselines import rule_alarms
from safety_monitor.learning.evaluate import check_set
from safety_monitor.learning.windows import episodes_from
from safety_monitor.runtime.predictor import FallPredictor
from safety_monitor.runtime.predictor_files import load_predictor


def decided_times_s(dataset: Dataset) -> dict[int, tuple[str, float]]:
    """Per episode index: the deciding fault's kind and the earliest time its fall is knowable."""
    # A set made before the sole release records none: it was made without.
    protocol = FaultProtocol(**{"sole_release": False, **dataset.info["protocol"]})  # type: ignore[arg-type]
    out: dict[int, tuple[str, float]] = {}
    for meta in dataset.episodes:
        kinds, starts, forces = _last(meta, "fault_kinds"), _last(meta, "fault_times_s"), _last(meta, "fault_forces_n")
        kind, start = str(kinds), float(starts)  # type: ignore[arg-type]
        if kind == "incipient":
            if protocol.directions == "omni":
                body, azimuth = _last(meta, "fault_bodies"), _last(meta, "fault_directions_deg")
                threshold = protocol.link_threshold_n("incipient", str(body), float(azimuth))  # type: ignore[arg-type]
            else:
                threshold = protocol.calibration["incipient_threshold_n"]
            start += min(threshold, float(forces)) / protocol.incipient_slope_nps  # type: ignore[arg-type]
        out[int(meta["episode_index"])] = (kind, start)  # type: ignore[call-overload]
    return out


def _last(meta: dict[str, object], field: str) -> object:
    """The last fault's entry of a per-fault list in an episode's metadata."""
    values = meta.get(field)
    if not isinstance(values, list) or not values:
        raise ValueError(f"episode {meta.get('episode_index')}: {field} must be a non-empty list")
    return values[-1]


def bound_report(model: FallPredictor, dataset: Dataset, name: str = "data") -> dict[str, Any]:
    check_set(dataset, model, name)  # another robot's set, or another rate, refused
    episodes = episodes_from(dataset, FEATURE_SETS[model.feature_set].classifier)
    decided = decided_times_s(dataset)
    alarms = {
        "cnn": cnn_alarms(model, episodes),
        "capture_point": rule_alarms("capture_point", model.baseline_thresholds["capture_point"], episodes),
    }
    groups: dict[str, list[int]] = {}
    for k, e in enumerate(episodes):
        if e.fell and e.fall_time_s is not None:
            kind = decided[e.index][0]
            key = kind if e.fault_type != "intermittent" else f"intermittent, then {kind}"
            groups.setdefault(key, []).append(k)
            groups.setdefault("all falls", []).append(k)
    report: dict[str, Any] = {}
    for key in ["all falls", *sorted(g for g in groups if g != "all falls")]:
        members = groups[key]
        fall = np.array([episodes[k].fall_time_s for k in members], dtype=float)
        when = np.array([decided[episodes[k].index][1] for k in members])
        entry: dict[str, Any] = {
            "falls": len(members),
            "bound_mean_s": float(np.mean(fall - when)),
            "bound_min_s": float(np.min(fall - when)),
        }
        for name, times in alarms.items():
            rows = np.array([n for n, k in enumerate(members) if times[k] is not None], dtype=int)
            t = np.array([times[members[n]] for n in rows], dtype=float)
            entry[name] = {"alarmed": len(rows)} | (_alarm_summary(fall[rows], when[rows], t) if len(rows) else {})
        report[key] = entry
    return report


def _alarm_summary(fall_s: np.ndarray, decided_s: np.ndarray, alarm_s: np.ndarray) -> dict[str, float]:
    lead, bound, delay = fall_s - alarm_s, fall_s - decided_s, alarm_s - decided_s
    return {
        "mean_lead_s": float(np.mean(lead)),
        "share_of_bound": float(np.mean(lead) / np.mean(bound)),
        "mean_delay_after_decided_s": float(np.mean(delay)),
        "p90_delay_after_decided_s": float(np.percentile(delay, 90)),
    }


def _f(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--data", action="append", required=True, help="a test set (repeatable)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    model = load_predictor(args.model)
    reports = {path: bound_report(model, load_dataset(path), path) for path in args.data}
    if args.json:
        print(json.dumps(reports))
        return
    print(
        "| set | deciding fault | falls | bound: mean / min lead [s] | CNN: mean lead [s] (share of the bound) "
        "| CNN: after decided, mean / p90 [s] | capture-point rule: mean lead [s] (share) | rule: after decided, "
        "mean / p90 [s] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for path, report in reports.items():
        for key, r in report.items():
            cells = [f"{_f(r['bound_mean_s'])} / {_f(r['bound_min_s'])}"]
            for name in ("cnn", "capture_point"):
                m = {"mean_lead_s": None, "share_of_bound": None, "mean_delay_after_decided_s": None}
                m |= {"p90_delay_after_decided_s": None} | r[name]
                share = "-" if m["share_of_bound"] is None else f"{m['share_of_bound']:.2f}"
                missed = "" if m["alarmed"] == r["falls"] else f", {r['falls'] - m['alarmed']} missed"
                cells.append(f"{_f(m['mean_lead_s'])} ({share}{missed})")
                cells.append(f"{_f(m['mean_delay_after_decided_s'])} / {_f(m['p90_delay_after_decided_s'])}")
            print(f"| {path} | {key} | {r['falls']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    run_main(main)

"""The CNN's first alarm against the capture-point rule's, trajectory by trajectory.

    python benchmarks/alarm_race.py --model safety_monitor/pretrained/talos --data data/talos-omni-test \
        [--held-out data/talos-omni] [--json]

For each set: the model's classifier at its threshold, the capture-point rule at the threshold
stored with the model (tuned on the same validation split), and an alarm on whichever of the two
comes first; FPR (with n safe), FNR, mean and min lead [s], and on how many falls each alarm came
first. ``--held-out DIR``: also the held-out test and intermittent episodes of a training set,
split as ``safety-monitor train`` splits it (the defaults of ``TrainConfig``). No timing: any
machine gives the same figures.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

from script_errors import run_main

from models.features import FEATURE_SETS
from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.baselines import rule_alarms
from safety_monitor.learning.evaluate import check_set
from safety_monitor.learning.metrics import first_alarms, outcomes, summarise
from safety_monitor.learning.train import TrainConfig
from safety_monitor.learning.windows import Episode, episodes_from, make_windows, split_episodes
from safety_monitor.runtime.numpy_cnn import fault_probability
from safety_monitor.runtime.predictor import FallPredictor
from safety_monitor.runtime.predictor_files import load_predictor


def cnn_alarms(model: FallPredictor, episodes: Sequence[Episode]) -> list[float | None]:
    """The classifier's first alarm per episode, on windows from the fault onset (as Table I)."""
    w = make_windows(
        episodes, from_fault=True, subtract_initial=model.subtract_initial, frame=model.classifier_dcm_frame
    )
    p = fault_probability(model.classifier, model.classifier_scaler.transform(w.x))
    return first_alarms(p, w.end_time_s, w.episode, len(episodes), model.threshold)


def first_of(a: Sequence[float | None], b: Sequence[float | None]) -> list[float | None]:
    """Per episode, the earlier of two alarm times (None where neither alarmed)."""
    out: list[float | None] = []
    for x, y in zip(a, b, strict=True):
        times = [t for t in (x, y) if t is not None]
        out.append(min(times) if times else None)
    return out


def race(model: FallPredictor, episodes: Sequence[Episode]) -> dict[str, Any]:
    cnn = cnn_alarms(model, episodes)
    rule = rule_alarms("capture_point", model.baseline_thresholds["capture_point"], episodes)
    out: dict[str, Any] = {}
    for name, alarms in (("cnn", cnn), ("capture_point", rule), ("first_of_both", first_of(cnn, rule))):
        s = summarise(outcomes(episodes, alarms))
        out[name] = {
            "fpr": s.fpr,
            "fpr_upper_95": s.fpr_upper_95,
            "fnr": s.fnr,
            "mean_lead_s": s.mean_lead_time_s,
            "min_lead_s": s.min_lead_time_s,
        }
    both = [(c, r) for e, c, r in zip(episodes, cnn, rule, strict=True) if e.fell and c is not None and r is not None]
    out["falls_alarmed_by_both"] = len(both)
    out["rule_first"] = sum(r < c - 1e-9 for c, r in both)
    out["cnn_first"] = sum(c < r - 1e-9 for c, r in both)
    out["safe"] = sum(not e.fell for e in episodes)
    out["falls"] = sum(e.fell for e in episodes)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--data", action="append", default=[], help="a test set (repeatable)")
    parser.add_argument("--held-out", help="a training set: its held-out test and intermittent episodes")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not args.data and not args.held_out:
        parser.error("give a test set (--data) or a training set (--held-out)")
    model = load_predictor(args.model)
    names = FEATURE_SETS[model.feature_set].classifier
    sets: dict[str, list[Episode]] = {}
    if args.held_out:
        training = load_dataset(args.held_out)
        check_set(training, model, args.held_out)  # another robot's set, or another rate, refused
        episodes = episodes_from(training, names)
        config = TrainConfig()
        simulated = [e for e in episodes if e.fault_type in ("abrupt", "incipient")]
        sets["held-out test"] = split_episodes(simulated, config.test_count, config.val_fraction, config.seed)[2]
        sets["intermittent"] = [e for e in episodes if e.fault_type == "intermittent"]
    for path in args.data:
        dataset = load_dataset(path)
        check_set(dataset, model, path)
        sets[path] = episodes_from(dataset, names)
    report = {name: race(model, episodes) for name, episodes in sets.items()}
    if args.json:
        print(json.dumps(report))
        return
    print(
        "| set | safe / falls | alarm | FPR (95 % bound) | FNR | mean / min lead [s] | first on falls alarmed by both |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, r in report.items():
        for alarm, label in (
            ("cnn", "CNN"),
            ("capture_point", "capture-point rule"),
            ("first_of_both", "first of both"),
        ):
            m = r[alarm]
            first = {
                "cnn": f"{r['cnn_first']} of {r['falls_alarmed_by_both']}",
                "capture_point": f"{r['rule_first']} of {r['falls_alarmed_by_both']}",
                "first_of_both": "",
            }[alarm]
            lead = "-" if m["mean_lead_s"] is None else f"{m['mean_lead_s']:.3f} / {m['min_lead_s']:.3f}"
            bound = "-" if m["fpr_upper_95"] is None else f"{m['fpr_upper_95']:.3f}"
            print(
                f"| {name} | {r['safe']} / {r['falls']} | {label} | {m['fpr']:.3f} ({bound}) | {m['fnr']:.3f} "
                f"| {lead} | {first} |"
            )


if __name__ == "__main__":
    run_main(main)

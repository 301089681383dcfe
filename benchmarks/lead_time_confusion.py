"""Where the lead-time classifier errs: its accuracy against the true time left to the fall.

    python benchmarks/lead_time_confusion.py --model safety_monitor/pretrained/g1 \
        --data data/g1-omni-test [--data DIR ...]

The model's lead-time classifier (with its tuned interval offsets, as ``safety-monitor
evaluate`` applies them) on every window of the set's falls between the fault onset and the
fall, as in the evaluation's accuracies: the share of windows classed in their true interval,
per band of the true lead time, then the [0,1] and (1,2] accuracies with the windows within
0.1 and 0.2 s of the 1 s boundary left out, then the accuracies by time since the onset per fault
type (an abrupt push lasts 0.075 s: a window that ends within it has not seen how hard it is) and
on the windows the critical fault classifier puts at or over its threshold (those the pipeline
answers; the monitor runs the lead-time classifier on no other). A classifier whose errors sit
at the boundary is as good as the timing the windows carry allows; errors far from it would be
the network's. No timing: any machine gives the same figures.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
from script_errors import run_main

from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.evaluate import fall_windows, predict_lead_time
from safety_monitor.runtime.predictor import lead_time_class
from safety_monitor.runtime.predictor_files import load_predictor

BANDS_S = (0.0, 0.5, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.5, 2.0)
SINCE_ONSET_S = ((0.0, 0.1), (0.1, 0.3), (0.3, np.inf))


def _share(hit: np.ndarray) -> str:
    return f"{hit.mean():.3f}" if hit.size else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--data", required=True, action="append")
    args = parser.parse_args()
    model = load_predictor(args.model)
    for path in args.data:
        falls, w, probability = fall_windows(model, load_dataset(path), path)
        classes, _ = predict_lead_time(model, model.lead_time_scaler.transform(w.x))
        lead = w.lead_time_s
        truth = lead_time_class(lead)
        hit = classes == truth
        print(
            f"\n{path}: {len(lead)} windows of {len(falls)} falls; accuracy [0,1] {_share(hit[truth == 0])}, "
            f"(1,2] {_share(hit[truth == 1])}"
        )
        print("\n| true lead time [s] | windows | classed in its interval |\n| --- | --- | --- |")
        for low, high in itertools.pairwise(BANDS_S):
            band = (lead > low) & (lead <= high)
            if band.any():
                print(f"| ({low:.1f}, {high:.1f}] | {int(band.sum())} | {_share(hit[band])} |")
        for margin in (0.1, 0.2):
            far = np.abs(lead - 1.0) > margin
            print(
                f"without the windows within {margin} s of 1 s: [0,1] {_share(hit[far & (truth == 0)])}, "
                f"(1,2] {_share(hit[far & (truth == 1)])}"
            )
        since = w.end_time_s - np.array([falls[k].fault_time_s for k in w.episode])
        kind = np.array([falls[k].fault_type for k in w.episode])
        print(
            "\n| windows | [0,1]: windows | classed right | (1,2]: windows | classed right |\n"
            "| --- | --- | --- | --- | --- |"
        )
        rows = [
            (f"{fault}, {low:g}-{high:g} s after the onset", (kind == fault) & (since >= low) & (since < high))
            for fault in sorted(set(kind))
            for low, high in SINCE_ONSET_S
        ]
        flagged = probability >= model.threshold
        rows += [(f"classifier at or over its threshold {model.threshold:.4f}", flagged), ("under it", ~flagged)]
        for label, mask in rows:
            cells = [f"{int(np.sum(mask & (truth == c)))} | {_share(hit[mask & (truth == c)])}" for c in (0, 1)]
            print(f"| {label} | {' | '.join(cells)} |")


if __name__ == "__main__":
    run_main(main)

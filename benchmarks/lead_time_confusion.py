"""Where the lead-time classifier errs: its accuracy against the true time left to the fall.

    python benchmarks/lead_time_confusion.py --model safety_monitor/pretrained/g1 \
        --data data/g1-omni-test [--data DIR ...]

The model's lead-time classifier (with its tuned interval offsets, as ``safety-monitor
evaluate`` applies them) on every window of the set's falls between the fault onset and the
fall, as in the evaluation's accuracies: the share of windows classed in their true interval,
per band of the true lead time, then the [0,1] and (1,2] accuracies with the windows within
0.1 and 0.2 s of the 1 s boundary left out. A classifier whose errors sit at the boundary is as
good as the timing the windows carry allows; errors far from it would be the network's. No
timing: any machine gives the same figures.
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
from script_errors import run_main

from models.features import FEATURE_SETS
from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.evaluate import predict_lead_time
from safety_monitor.learning.windows import episodes_from, make_windows
from safety_monitor.runtime.predictor import lead_time_class
from safety_monitor.runtime.predictor_files import load_predictor

BANDS_S = (0.0, 0.5, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.5, 2.0)


def _share(hit: np.ndarray) -> str:
    return f"{hit.mean():.3f}" if hit.size else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--data", required=True, action="append")
    args = parser.parse_args()
    model = load_predictor(args.model)
    names = FEATURE_SETS[model.feature_set].lead_time
    for path in args.data:
        falls = [e for e in episodes_from(load_dataset(path), names) if e.fell]
        w = make_windows(
            falls, from_fault=True, subtract_initial=model.subtract_initial, frame=model.lead_time_dcm_frame
        )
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


if __name__ == "__main__":
    run_main(main)

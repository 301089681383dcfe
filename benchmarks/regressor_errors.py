"""Where the lead-time regressor's errors are: per window within 1 s of the fall.

    python benchmarks/regressor_errors.py --model safety_monitor/pretrained/talos \
        --data data/talos-omni-test [--worst 8]

The model's regressor on every window of the set's falls between the fault onset and the fall
with at most 1 s to go (the windows its max error is taken over, as in ``safety-monitor
evaluate``), its absolute error [s] broken down by the time left to the fall, the time since
the onset, the fault type, the pushed link and whether the critical fault classifier puts the
window at or over its threshold (the windows the pipeline answers; the monitor runs the
regressor on no other): mean, p99, max and the share of windows off by more than 0.05 s (the
omnidirectional issue's target for the max); then the worst windows. No timing: any machine
gives the same figures.
"""

from __future__ import annotations

import argparse

import numpy as np
from script_errors import positive_int, run_main

from safety_monitor.data.dataset import load_dataset
from safety_monitor.learning.evaluate import fall_windows
from safety_monitor.runtime.numpy_cnn import NumpyCnn
from safety_monitor.runtime.predictor_files import load_predictor

TARGET_S = 0.05


def _row(label: str, error: np.ndarray) -> str:
    if not len(error):
        return f"| {label} | 0 | - | - | - | - |"
    return (
        f"| {label} | {len(error)} | {error.mean():.4f} | {np.quantile(error, 0.99):.3f} | {error.max():.3f} "
        f"| {np.mean(error > TARGET_S):.3f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--data", required=True)
    parser.add_argument("--worst", type=positive_int, default=8, help="list this many worst windows")
    args = parser.parse_args()
    model = load_predictor(args.model)
    falls, w, probability = fall_windows(model, load_dataset(args.data), args.data)
    flagged = probability >= model.threshold
    near = w.lead_time_s <= 1.0
    x = model.lead_time_scaler.transform(w.x[near])
    predicted = NumpyCnn(model.regressor, model.window)(x)[:, 0]
    lead = w.lead_time_s[near]
    error = np.abs(predicted - lead)
    owner = w.episode[near]
    since = w.end_time_s[near] - np.array([falls[k].fault_time_s for k in owner])
    per_fall = np.zeros(len(falls))
    np.maximum.at(per_fall, owner, error)
    print(
        f"{args.data}: {len(error)} windows of {len(falls)} falls; max {error.max():.3f} s, mean {error.mean():.4f} s; "
        f"{int(np.sum(per_fall > TARGET_S))} falls have a window off by more than {TARGET_S} s"
    )
    print("\n| windows | n | mean [s] | p99 [s] | max [s] | share > 0.05 s |\n| --- | --- | --- | --- | --- | --- |")
    for low in np.arange(0.0, 1.0, 0.2):
        mask = (lead >= low - 1e-9) & (lead < low + 0.2 - 1e-9) if low < 0.8 else lead >= low - 1e-9
        print(_row(f"{low:.1f}-{low + 0.2:.1f} s to the fall", error[mask]))
    for low, high in ((0.0, 0.05), (0.05, 0.1), (0.1, 0.25), (0.25, 0.5), (0.5, 1.0), (1.0, 1.5), (1.5, np.inf)):
        print(_row(f"{low:g}-{high:g} s after the onset", error[(since >= low) & (since < high)]))
    print(_row(f"classifier at or over its threshold {model.threshold:.4f}", error[flagged[near]]))
    print(_row("classifier under it", error[~flagged[near]]))
    for kind in sorted({e.fault_type for e in falls}):
        print(_row(kind, error[np.array([falls[k].fault_type == kind for k in owner])]))
    for body in sorted({e.body for e in falls}):
        print(_row(f"pushed on {body}", error[np.array([falls[k].body == body for k in owner])]))
    print("\n| error [s] | predicted [s] | true [s] | after the onset [s] | fault | link | azimuth [deg] |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for i in np.argsort(error)[::-1][: args.worst]:
        e = falls[owner[i]]
        print(
            f"| {error[i]:.3f} | {predicted[i]:.3f} | {lead[i]:.3f} | {since[i]:.2f} | {e.fault_type} | {e.body} "
            f"| {e.direction_deg:.0f} |"
        )


if __name__ == "__main__":
    run_main(main)

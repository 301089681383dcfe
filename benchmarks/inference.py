"""Per-window inference time of the fall predictor: NumPy runtime vs torch eager, side by side.

Run: python benchmarks/inference.py [--model DIR (default: the shipped Talos predictor)] [--samples 5000]
One thread for both (torch.set_num_threads(1); NumPy's BLAS through the environment, set before
it loads: until 2026-12-24 it ran the 256-window batch on both cores, 0.3 to 24 ms a call with
the host's load); single windows, as the online monitor runs them, and a batch of 256 windows, as
offline evaluation runs them.
"""

from __future__ import annotations

import os

# Before NumPy loads its BLAS (importing safety_monitor loads NumPy): safety_monitor.workers'
# SINGLE_THREAD_ENV, written out.
os.environ.update({"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})

import argparse
import time

import numpy as np
import torch
from script_errors import positive_int, run_main

from safety_monitor.learning.cnn import Cnn1d
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.numpy_cnn import NumpyCnn
from safety_monitor.runtime.predictor_files import load_predictor


def _torch_net(params: dict[str, np.ndarray], config) -> Cnn1d:  # type: ignore[no-untyped-def]
    net = Cnn1d(config)
    net.load_state_dict({k: torch.from_numpy(v) for k, v in params.items()})
    return net.eval()


def _time(fn, samples: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    out = np.empty(samples)
    for i in range(samples):
        t = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t
    return out * 1e6


def _compare(name, params, config, window, rng, samples) -> None:  # type: ignore[no-untyped-def]
    x = rng.random((256, window, config.features), dtype=np.float32)
    runtime = NumpyCnn(params, window)
    net = _torch_net(params, config)
    one, batch = torch.from_numpy(x[:1]), torch.from_numpy(x)
    with torch.no_grad():
        for _ in range(200):
            net(one)
            runtime.one(x[0])
        t_torch = _time(lambda: net(one), samples)
        t_numpy = _time(lambda: runtime.one(x[0]), samples)
        t_torch_b = _time(lambda: net(batch), max(samples // 20, 50))
        t_numpy_b = _time(lambda: runtime(x), max(samples // 20, 50))
    p50, p99 = (lambda a: np.percentile(a, 50)), (lambda a: np.percentile(a, 99))
    print(f"{name}:")
    print(
        f"  one window   torch eager p50 {p50(t_torch):7.1f} us p99 {p99(t_torch):7.1f} us | "
        f"numpy p50 {p50(t_numpy):6.1f} us p99 {p99(t_numpy):6.1f} us | numpy {p50(t_torch) / p50(t_numpy):.1f}x faster"
    )
    print(
        f"  256 windows  torch eager p50 {p50(t_torch_b):7.1f} us | numpy p50 {p50(t_numpy_b):7.1f} us | "
        f"ratio {p50(t_torch_b) / p50(t_numpy_b):.1f}x"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", default=str(pretrained_dir("talos")))
    parser.add_argument("--samples", type=positive_int, default=5000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = load_predictor(args.model)
    rng = np.random.default_rng(0)
    print(
        f"model {args.model}: {model.classifier_config.features} features x {model.window} samples, "
        f"{model.classifier_config.filters} filters, hidden {model.classifier_config.hidden}"
    )
    for name, params, config in (
        ("critical fault classifier", model.classifier, model.classifier_config),
        ("lead-time classifier", model.lead_time_classifier, model.lead_time_config),
        ("lead-time regressor", model.regressor, model.regressor_config),
    ):
        _compare(name, params, config, model.window, rng, args.samples)
    wall = model.training.get("wall_s")
    if wall is not None:
        print(f"training wall time (recorded in the model): {float(wall):.1f} s")  # type: ignore[arg-type]


if __name__ == "__main__":
    run_main(main)

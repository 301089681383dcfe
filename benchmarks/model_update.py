"""Time of one whole-body model update (state read from MuJoCo + balance quantities), p50/p99.

Run: python benchmarks/model_update.py [--robot talos] [--samples 5000]
Measured side by side in one run: the MuJoCo read, the Pinocchio update, and one MuJoCo step.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from script_errors import positive_int, run_main

from controller.standing import settle
from models.mujoco_adapter import MujocoStateReader
from models.whole_body import WholeBodyModel
from robots import load_spec


def _percentiles(samples_s: list[float]) -> str:
    us = np.array(samples_s) * 1e6
    return f"p50 {np.percentile(us, 50):7.1f} us   p99 {np.percentile(us, 99):7.1f} us"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--samples", type=positive_int, default=5000)
    args = parser.parse_args()
    spec = load_spec(args.robot)
    scene, data, _, _ = settle(spec, 1.0)
    reader = MujocoStateReader(scene)
    body = WholeBodyModel(spec)
    read_s, update_s, step_s = [], [], []
    ctrl = np.array(data.ctrl)
    for _ in range(args.samples):
        t0 = time.perf_counter()
        state = reader.read(data)
        t1 = time.perf_counter()
        body.update(state)
        t2 = time.perf_counter()
        data.ctrl[:] = ctrl
        mujoco.mj_step(scene.model, data)
        t3 = time.perf_counter()
        read_s.append(t1 - t0)
        update_s.append(t2 - t1)
        step_s.append(t3 - t2)
    print(f"{spec.name}: {args.samples} samples, contacts {data.ncon}")
    print(f"  read MuJoCo state     {_percentiles(read_s)}")
    print(f"  whole-body update     {_percentiles(update_s)}")
    print(f"  read + update         {_percentiles([a + b for a, b in zip(read_s, update_s, strict=True)])}")
    print(f"  MuJoCo step (1 ms)    {_percentiles(step_s)}")
    print(f"  update / step ratio   {np.median(update_s) / np.median(step_s):.2f}")


if __name__ == "__main__":
    run_main(main)

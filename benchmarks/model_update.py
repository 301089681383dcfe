"""Time of one whole-body model update (state read from MuJoCo + balance quantities), p50/p99.

Run: python benchmarks/model_update.py [--robot talos] [--samples 5000]
Measured side by side in one run: the MuJoCo read, the Pinocchio update, and one MuJoCo step,
on a robot kept standing by the joint PD that settled it (until 2026-12-24 its last torques were
held instead, and the robot fell during the samples: Talos's CoM 0.87 -> 0.49 m in 2 s, G1 lying
down). Printed: the CoM's height at the first and the last sample.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from script_errors import positive_int, run_main

from controller.posture_pd import PosturePD
from controller.standing import settle
from models.mujoco_adapter import MujocoStateReader
from models.whole_body import WholeBodyModel
from robots import load_spec
from robots.pinocchio_model import standing_configuration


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
    pd = PosturePD(body.model, standing_configuration(spec, body.model), spec.pd_kp, spec.pd_kd)
    read_s, update_s, step_s, com_z = [], [], [], []
    for _ in range(args.samples):
        t0 = time.perf_counter()
        state = reader.read(data)
        t1 = time.perf_counter()
        balance = body.update(state)
        t2 = time.perf_counter()
        mujoco.mj_step(scene.model, data)
        t3 = time.perf_counter()
        read_s.append(t1 - t0)
        update_s.append(t2 - t1)
        step_s.append(t3 - t2)
        com_z.append(float(balance.com[2]))
        data.ctrl[scene.actuator_ids] = pd.torques(reader.configuration(data), reader.velocity(data))
    print(
        f"{spec.name}: {args.samples} samples, contacts {data.ncon}, "
        f"CoM height {com_z[0]:.3f} m at the first sample, {com_z[-1]:.3f} m at the last"
    )
    print(f"  read MuJoCo state     {_percentiles(read_s)}")
    print(f"  whole-body update     {_percentiles(update_s)}")
    print(f"  read + update         {_percentiles([a + b for a, b in zip(read_s, update_s, strict=True)])}")
    print(f"  MuJoCo step (1 ms)    {_percentiles(step_s)}")
    print(f"  update / step ratio   {np.median(update_s) / np.median(step_s):.2f}")


if __name__ == "__main__":
    run_main(main)

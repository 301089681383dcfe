"""The joints' position ranges in the whole-body QP: the acceleration bounds' algebra, and a joint
driven toward a reference past its range that stops at the range's end."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.standing_qp import StandingQP
from controller.tasks import JointPositionLimits
from robots import TALOS
from robots.errors import InvalidConfigError
from robots.pinocchio_model import build_pinocchio_model, standing_configuration
from robots.scene import build_scene


def test_the_bounds_brake_just_in_time_and_never_harder_than_the_cap() -> None:
    """Held for one period, a_max leaves the joint exactly where braking at B stops it on its
    upper limit (a_min: on its lower one); past that point the bound is -B (+B); the interval is
    never empty."""
    model = build_pinocchio_model(TALOS)
    brake, dt = 50.0, 0.002
    limits = JointPositionLimits(model, period_s=dt, max_braking_radps2=brake)
    rng = np.random.default_rng(3)
    q = standing_configuration(TALOS, model)
    v = np.zeros(model.nv)
    for _ in range(200):
        q[7:] = rng.uniform(limits.q_min - 0.1, limits.q_max + 0.1)
        v[6:] = rng.normal(scale=3.0, size=model.nv - 6)
        a_min, a_max = limits.bounds(q, v)
        assert np.all(a_min <= a_max)
        assert np.all(a_max >= -brake) and np.all(a_min <= brake)
        for a, limit, sense in ((a_max, limits.q_max, 1.0), (a_min, limits.q_min, -1.0)):
            v1 = v[6:] + a * dt
            q1 = q[7:] + 0.5 * (v[6:] + v1) * dt
            stop = q1 + v1 * np.abs(v1) / (2 * brake)  # where braking at B stops it
            free = (sense * a > -brake) & (sense * v1 >= 0) & (a_min < a_max)  # not capped, heading for it
            np.testing.assert_allclose(stop[free], limit[free], atol=1e-9)
    # At rest in the middle of a wide range the bound is far above anything asked for.
    q = standing_configuration(TALOS, model)
    a_min, a_max = limits.bounds(q, np.zeros(model.nv))
    knee = model.joints[model.getJointId("leg_left_4_joint")].idx_v - 6
    assert a_max[knee] > 1e3 and a_min[knee] < -1e3


def test_an_absent_limit_leaves_the_joint_unbounded_and_a_bad_horizon_is_refused() -> None:
    model = build_pinocchio_model(TALOS)
    model.upperPositionLimit[7] = np.inf
    model.lowerPositionLimit[8] = -1e308  # Pinocchio's own mark of "no limit"
    limits = JointPositionLimits(model)
    a_min, a_max = limits.bounds(standing_configuration(TALOS, model), np.zeros(model.nv))
    assert a_max[0] == np.inf and np.isfinite(a_min[0])
    assert a_min[1] == -np.inf and np.isfinite(a_max[1])
    with pytest.raises(InvalidConfigError, match="period_s"):
        JointPositionLimits(model, period_s=0.0)
    model.lowerPositionLimit[9] = model.upperPositionLimit[9] + 1.0
    with pytest.raises(InvalidConfigError, match="lower position limit"):
        JointPositionLimits(model)


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_a_joint_sent_past_its_range_stops_at_its_end(solver: str) -> None:
    """The left hip yaw's posture reference 2 rad past its range under a stiff posture PD, Talos
    standing in MuJoCo for 1 s: without the bounds the hip goes 0.05 rad past its range (MuJoCo's
    limits are soft; the joint that went past when the standing soles spun); with them it stops at
    its end, and the robot keeps standing."""
    excess = {}
    for on in (False, True):
        controller = StandingQP(TALOS, replace(gains_for("talos"), joint_limits=on, posture_kp=300.0), solver=solver)
        model = controller.model
        joint = model.getJointId("leg_left_1_joint")
        iq = model.joints[joint].idx_q
        loop = ControlLoop(build_scene(TALOS), controller)
        loop.reset(standing_configuration(TALOS, model))
        low = float(model.lowerPositionLimit[iq])
        controller.posture_task.q_ref[iq] = low - 2.0
        mj_joint = mujoco.mj_name2id(loop.scene.model, mujoco.mjtObj.mjOBJ_JOINT, "leg_left_1_joint")
        address = loop.scene.model.jnt_qposadr[mj_joint]
        worst = [0.0]

        def watch(loop: ControlLoop, address: int = address, low: float = low, worst: list[float] = worst) -> None:
            worst[0] = max(worst[0], low - float(loop.data.qpos[address]))

        loop.run(1.0, on_plant_step=watch)
        assert loop.counters.solver_failures == 0
        assert float(loop.data.subtree_com[loop.scene.base_body_id][2]) > 0.8  # still standing
        excess[on] = worst[0]
    assert excess[False] > 0.03
    assert excess[True] < 0.002

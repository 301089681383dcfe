"""Each task's rows and cost entries against finite differences or an independent computation."""

from __future__ import annotations

from functools import partial

import numpy as np
import pinocchio as pin
import pytest

from controller.standing_qp import StandingQP
from models.capture_point import GRAVITY_MPS2
from models.support_polygon import nearest_point_in_polygon, polygon_edges, signed_distance_to_edges
from robots import G1, TALOS
from tests.controller.qp_helpers import make_qp, random_state, second_difference


@pytest.fixture(scope="module", params=[TALOS, G1], ids=lambda s: s.name)
def qp(request: pytest.FixtureRequest) -> StandingQP:
    return make_qp(request.param)


def test_com_rows_are_the_com_acceleration(qp: StandingQP) -> None:
    # Jcom dv + dJcom v (the rows' left side plus their drift) against d^2/dt^2 centerOfMass(q(t)).
    model, f, task = qp.model, qp.formulation, qp.com_task
    data = model.createData()

    def com(q: np.ndarray) -> np.ndarray:
        return pin.centerOfMass(model, data, q).copy()

    rng = np.random.default_rng(0)
    for _ in range(5):
        q, v, dv = random_state(qp, rng)
        terms = f.update(q, v)
        rows, dv_cols = f.rows(task.name), f.layout.dv
        drift = task.desired_acceleration(terms) - rows.l  # the rows' right side is a_des - drift
        velocity, acceleration = second_difference(model, (q, v, dv), com)
        np.testing.assert_allclose(rows.A[:, dv_cols] @ v, velocity, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(rows.A[:, dv_cols] @ dv + drift, acceleration, rtol=1e-5, atol=1e-5)
        np.testing.assert_array_equal(rows.l, rows.u)
        np.testing.assert_array_equal(rows.A[:, f.layout.slacks[task.name]], -np.eye(3))


def test_com_target_is_the_capture_point_law(qp: StandingQP) -> None:
    # Unclamped, xi_dot = c_dot + c_ddot / omega0 must be -k (xi - xi_ref); the height follows its PD.
    task, f = qp.com_task, qp.formulation
    rng = np.random.default_rng(1)
    q, v, _ = random_state(qp, rng, spread=0.0)
    v *= 0.05
    terms = f.update(q, v)
    com, vcom = terms.com.copy(), terms.vcom.copy()
    omega = np.sqrt(GRAVITY_MPS2 / (com[2] - task.ground_z_m))
    saved, saved_margin = task.support_box.copy(), task.cmp_margin_m
    try:
        task.support_box = np.array([[-10.0, -10.0], [10.0, 10.0]])  # nothing clamps
        acc = task.desired_acceleration(terms)
        xi = com[:2] + vcom[:2] / omega
        np.testing.assert_allclose(vcom[:2] + acc[:2] / omega, -task.dcm_gain * (xi - task.com_ref[:2]), atol=1e-12)
        height = task.height_kp * (task.com_ref[2] - com[2]) - task.height_kd * vcom[2]
        assert acc[2] == pytest.approx(height)
        # A box far ahead and left clamps the desired ZMP to its near corner: c_ddot = omega0^2
        # (c - corner); with a CMP margin the pivot may go that far past the corner, toward the CoM.
        task.support_box = np.array([[0.5, 0.5], [0.6, 0.6]])
        task.cmp_margin_m = 0.0
        np.testing.assert_allclose(task.desired_acceleration(terms)[:2], omega**2 * (com[:2] - 0.5))
        task.cmp_margin_m = 0.05
        np.testing.assert_allclose(task.desired_acceleration(terms)[:2], omega**2 * (com[:2] - 0.45))
        # On a support polygon (the stepping controller's) the desired ZMP is its nearest point, with
        # no margin: the same corner of the same box, and on a diamond beyond it the nearest vertex.
        task.support_edges = polygon_edges([(0.5, 0.5), (0.6, 0.5), (0.6, 0.6), (0.5, 0.6)])
        acc = task.desired_acceleration(terms)
        np.testing.assert_allclose(acc[:2], omega**2 * (com[:2] - 0.5))
        task.support_edges = polygon_edges([(1.0, 0.0), (1.2, 0.2), (1.0, 0.4), (0.8, 0.2)])
        acc = task.desired_acceleration(terms)
        xi = com[:2] + vcom[:2] / omega
        zmp = xi + task.dcm_gain / omega * (xi - task.com_ref[:2])
        expected = nearest_point_in_polygon(task.support_edges, float(zmp[0]), float(zmp[1]))
        np.testing.assert_allclose(acc[:2], omega**2 * (com[:2] - np.array(expected)))
        assert signed_distance_to_edges(task.support_edges, *expected) == pytest.approx(0.0, abs=1e-12)
    finally:
        task.support_box, task.cmp_margin_m = saved, saved_margin
        task.support_edges = None


def test_torso_rows_are_the_frame_angular_acceleration(qp: StandingQP) -> None:
    # log3(R(t) R(0)') = omega t + alpha t^2 / 2 + O(t^3) (world-aligned): J_w v is omega, and
    # J_w dv + dJ_w v (the rows' left side plus their drift) is alpha.
    model, f, task = qp.model, qp.formulation, qp.torso_task
    data = model.createData()

    def rotation(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[task.frame_id].rotation.copy()

    def turned(q: np.ndarray, start: np.ndarray) -> np.ndarray:
        return pin.log3(rotation(q) @ start.T)

    rng = np.random.default_rng(2)
    for _ in range(5):
        q, v, dv = random_state(qp, rng)
        f.update(q, v)
        rows = f.rows(task.name)
        J = rows.A[:, f.layout.dv]
        omega = J @ v
        drift = task.kp * pin.log3(task.rotation_ref @ rotation(q).T) - task.kd * omega - rows.l
        velocity, acceleration = second_difference(model, (q, v, dv), partial(turned, start=rotation(q)))
        np.testing.assert_allclose(omega, velocity, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(J @ dv + drift, acceleration, rtol=1e-5, atol=1e-5)


def test_torso_target_turns_back_toward_the_reference(qp: StandingQP) -> None:
    # Yawed by a small angle, at rest: the target's z component is -kp * angle (less the drift, 0 at rest).
    f, task = qp.formulation, qp.torso_task
    q = qp.q_ref.copy()
    angle = 0.01
    base = pin.Quaternion(q[6], *q[3:6]).matrix()  # (w, x, y, z); q stores (x, y, z, w)
    q[3:7] = pin.Quaternion(pin.utils.rpyToMatrix(0.0, 0.0, angle) @ base).coeffs()  # yawed in the world
    f.update(q, np.zeros(qp.nv))
    assert f.rows(task.name).l[2] == pytest.approx(-task.kp * angle, rel=1e-6)


def test_posture_cost_is_minimised_by_the_joint_pd(qp: StandingQP) -> None:
    # 1/2 w dv_j^2 + g_j dv_j is minimal at -g_j / w = kp (q_ref - q) - kd v, on the joints only.
    f, task = qp.formulation, qp.posture_task
    q, v, _ = random_state(qp, np.random.default_rng(3))
    f.update(q, v)
    joints = slice(6, qp.nv)
    np.testing.assert_array_equal(np.diag(f.H)[joints], task.weight)
    expected = task.kp * (qp.q_ref[7:] - q[7:]) - task.kd * v[6:]
    np.testing.assert_allclose(-f.g[joints] / np.diag(f.H)[joints], expected, rtol=1e-12)
    assert not f.g[:6].any() and not f.g[qp.nv :].any()


def test_wrench_regularisation_weighs_every_active_contact(talos_qp: StandingQP) -> None:
    f = talos_qp.formulation
    weight = talos_qp.gains.force_weight
    for columns in f.layout.wrenches.values():
        np.testing.assert_array_equal(np.diag(f.H)[columns], weight)
    assert len(f.layout.wrenches) == 2
    removed = talos_qp.remove_contact(TALOS.soles[0].frame)
    try:
        assert list(f.layout.wrenches) == [TALOS.soles[1].frame]
        np.testing.assert_array_equal(np.diag(f.H)[f.layout.wrenches[TALOS.soles[1].frame]], weight)
    finally:
        talos_qp.add_contact(removed)


@pytest.fixture(scope="module")
def talos_qp() -> StandingQP:
    return make_qp(TALOS)

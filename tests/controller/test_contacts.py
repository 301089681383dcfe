"""The sole contact's rows: motion rows against finite differences of the sole placement, the
wrench rows against wrenches just inside and just outside each face of the cone and the CoP box."""

from __future__ import annotations

from functools import partial

import numpy as np
import pinocchio as pin
import pytest

from controller.standing_qp import StandingQP
from robots import G1, TALOS
from tests.controller.qp_helpers import make_qp, random_state, second_difference


@pytest.fixture(scope="module", params=[TALOS, G1], ids=lambda s: s.name)
def qp(request: pytest.FixtureRequest) -> StandingQP:
    return make_qp(request.param)


def test_motion_rows_are_the_sole_velocity_and_acceleration(qp: StandingQP) -> None:
    # log6(M(0)^-1 M(t)) = V t + a t^2 / 2 + O(t^3) for the LOCAL twist V and its derivative a:
    # the rows' J v is V, and J dv + dJ v (the rows' left side plus their drift) is a.
    model, f = qp.model, qp.formulation
    data = model.createData()

    def moved(q: np.ndarray, frame: int, start: pin.SE3) -> np.ndarray:
        pin.framesForwardKinematics(model, data, q)
        return pin.log6(start.actInv(data.oMf[frame])).vector

    rng = np.random.default_rng(4)
    for contact in f.contacts:
        for _ in range(4):
            q, v, dv = random_state(qp, rng)
            f.update(q, v)
            rows = f.rows(f"{contact.name}/motion")
            J = rows.A[:, f.layout.dv]
            np.testing.assert_array_equal(J, contact.jacobian)
            drift = -rows.l - contact.kd * (J @ v)  # the rows' right side is -kd J v - drift
            pin.framesForwardKinematics(model, data, q)
            start = pin.SE3(data.oMf[contact.frame_id])
            value = partial(moved, frame=contact.frame_id, start=start)
            velocity, acceleration = second_difference(model, (q, v, dv), value)
            np.testing.assert_allclose(J @ v, velocity, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(J @ dv + drift, acceleration, rtol=1e-5, atol=1e-4)
            np.testing.assert_array_equal(rows.l, rows.u)


def _wrench_rows(qp: StandingQP, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f = qp.formulation
    rows = f.rows(f"{name}/wrench")
    return rows.A[:, f.layout.wrenches[name]], rows.l, rows.u


def _violated(qp: StandingQP, name: str, wrench: np.ndarray) -> list[int]:
    C, l, u = _wrench_rows(qp, name)
    value = C @ wrench
    return [int(i) for i in np.flatnonzero((value > u) | (value < l))]


def test_a_wrench_inside_the_cone_and_cop_box_satisfies_every_row(qp: StandingQP) -> None:
    g = qp.gains
    for sole in qp.spec.soles:
        hx, hy = g.cop_margin * sole.length_m / 2, g.cop_margin * sole.width_m / 2
        fz = 200.0
        for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
            # Near a corner of the pyramid and of the CoP rectangle: CoP (x, y) = (-ty / fz, tx / fz).
            f_t = 0.99 * g.friction * fz
            cop = (0.99 * sx * hx, 0.99 * sy * hy)
            wrench = np.array([sx * f_t / np.sqrt(2), sy * f_t / np.sqrt(2), fz, cop[1] * fz, -cop[0] * fz, 1.0])
            assert _violated(qp, sole.frame, wrench) == []
        assert _violated(qp, sole.frame, np.array([0.0, 0.0, 1.01 * g.min_normal_force_n, 0, 0, 0])) == []


def test_a_wrench_just_outside_a_face_violates_that_row_only(qp: StandingQP) -> None:
    g = qp.gains
    fz = 200.0
    for sole in qp.spec.soles:
        hx, hy = g.cop_margin * sole.length_m / 2, g.cop_margin * sole.width_m / 2
        slip, out_x, out_y = 1.01 * g.friction * fz, 1.01 * hx, 1.01 * hy
        cases = {
            0: [slip, 0, fz, 0, 0, 0],  # fx > mu fz
            1: [-slip, 0, fz, 0, 0, 0],  # fx < -mu fz
            2: [0, slip, fz, 0, 0, 0],  # fy > mu fz
            3: [0, -slip, fz, 0, 0, 0],  # fy < -mu fz
            4: [0, 0, fz, 0, -out_x * fz, 0],  # CoP x = -ty / fz > hx
            5: [0, 0, fz, 0, out_x * fz, 0],  # CoP x < -hx
            6: [0, 0, fz, out_y * fz, 0, 0],  # CoP y = tx / fz > hy
            7: [0, 0, fz, -out_y * fz, 0, 0],  # CoP y < -hy
            8: [0, 0, 0.99 * g.min_normal_force_n, 0, 0, 0],  # fz < f_min
        }
        for row, wrench in cases.items():
            assert _violated(qp, sole.frame, np.array(wrench, dtype=float)) == [row], (sole.frame, row)


def test_motion_rows_pattern_holds_the_jacobian(qp: StandingQP) -> None:
    f = qp.formulation
    rng = np.random.default_rng(5)
    for contact in f.contacts:
        mask = contact.motion_structure(f.tree, f.layout)
        assert not mask[:, f.nv :].any()
        for _ in range(10):
            q, v, _ = random_state(qp, rng, spread=1.0)
            f.update(q, v)
            assert not f.rows(f"{contact.name}/motion").A[~mask].any()
        # Only the leg carrying the sole (and the base) moves it.
        assert 6 < mask[0].sum() < qp.nv


@pytest.mark.parametrize("spec", [TALOS, G1], ids=lambda s: s.name)
def test_the_torsion_limit_bounds_the_yaw_torque_by_friction_over_the_sole(spec) -> None:  # type: ignore[no-untyped-def]
    """With ``torsion_limit`` (the stepping controller's), two more rows: |tz| <= mu r fz, r two
    thirds of the smaller CoP half-size; every other row as before. Without it, any tz passes."""
    from dataclasses import replace

    from controller.gains import gains_for
    from robots.pinocchio_model import standing_configuration

    gains = replace(gains_for(spec.name), torsion_limit=True)
    limited = StandingQP(spec, gains)
    limited.reset(standing_configuration(spec, limited.model))
    plain = StandingQP(spec, replace(gains_for(spec.name), torsion_limit=False))
    plain.reset(standing_configuration(spec, plain.model))
    fz = 300.0
    for sole in spec.soles:
        radius = 2 / 3 * min(gains.cop_margin * sole.length_m / 2, gains.cop_margin * sole.width_m / 2)
        bound = gains.friction * radius * fz
        assert _wrench_rows(limited, sole.frame)[0].shape[0] == 11
        assert _violated(limited, sole.frame, np.array([0, 0, fz, 0, 0, 0.99 * bound])) == []
        assert _violated(limited, sole.frame, np.array([0, 0, fz, 0, 0, -0.99 * bound])) == []
        assert _violated(limited, sole.frame, np.array([0, 0, fz, 0, 0, 1.01 * bound])) == [9]
        assert _violated(limited, sole.frame, np.array([0, 0, fz, 0, 0, -1.01 * bound])) == [10]
        assert _violated(plain, sole.frame, np.array([0, 0, fz, 0, 0, 100 * bound])) == []
        # The other nine rows are the plain contact's.
        for a, b in zip(_wrench_rows(limited, sole.frame), _wrench_rows(plain, sole.frame), strict=True):
            np.testing.assert_array_equal(a[:9], b)
    # Its rows' structure is what the tree-derived sparsity pattern says (the OSQP pattern).
    _, a_mask = limited.formulation.sparsity()
    assert not (limited.formulation.A[~a_mask]).any()


def _corner_wrench(corners: list[tuple[float, float]], forces: np.ndarray) -> np.ndarray:
    """The wrench [f; tau] at the sole frame's origin of forces (4, 3) at the corners (x, y, 0)."""
    x = np.array([c[0] for c in corners])
    y = np.array([c[1] for c in corners])
    fx, fy, fz = forces.T
    return np.array([fx.sum(), fy.sum(), fz.sum(), (y * fz).sum(), -(x * fz).sum(), (x * fy - y * fx).sum()])


def _made_by_corner_forces(corners: list[tuple[float, float]], mu: float, wrench: np.ndarray) -> bool:
    """Whether forces at the corners, each in the friction pyramid |fx|, |fy| <= mu fz, make
    ``wrench``: a linear program (scipy's HiGHS; scipy comes with qpsolvers and OSQP)."""
    from scipy.optimize import linprog

    a_eq = np.zeros((6, 12))
    for i, (x, y) in enumerate(corners):
        a_eq[:, 3 * i : 3 * i + 3] = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, y], [0, 0, -x], [-y, x, 0]]
    pyramid = []
    for i in range(4):
        for axis in (0, 1):
            for sign in (1, -1):
                row = np.zeros(12)
                row[3 * i + axis], row[3 * i + 2] = sign, -mu
                pyramid.append(row)
    result = linprog(
        np.zeros(12), A_ub=np.array(pyramid), b_ub=np.zeros(len(pyramid)), A_eq=a_eq, b_eq=wrench,
        bounds=[(None, None), (None, None), (0, None)] * 4, method="highs",
    )  # fmt: skip
    return bool(result.status == 0)


@pytest.mark.parametrize("spec", [TALOS, G1], ids=lambda s: s.name)
def test_the_contact_wrench_cone_is_what_forces_at_the_corners_make(spec) -> None:  # type: ignore[no-untyped-def]
    """With ``contact_wrench_cone`` (the stepping controller's) the wrench rows accept exactly the
    wrenches that forces at the shrunk sole's corners, each in the friction pyramid, make: every
    such wrench passes (random forces, half of them on the pyramid's edges), every wrench the
    rows pass is made by some (a linear program finds the forces), and of the wrenches the
    nine separate rows pass, the ones the new rows refuse are made by none. Without it the rows
    accept such wrenches: the CoP at a corner with the yaw torque the tangential force cannot
    give."""
    from dataclasses import replace

    from controller.gains import gains_for
    from robots.pinocchio_model import standing_configuration

    gains = replace(gains_for(spec.name), contact_wrench_cone=True)
    qp = StandingQP(spec, gains)
    qp.reset(standing_configuration(spec, qp.model))
    plain = make_qp(spec)
    mu = gains.friction
    rng = np.random.default_rng(11)
    for sole in spec.soles:
        hx, hy = gains.cop_margin * sole.length_m / 2, gains.cop_margin * sole.width_m / 2
        corners = [(sx * hx, sy * hy) for sx in (1, -1) for sy in (1, -1)]
        C, _, u = _wrench_rows(qp, sole.frame)
        assert C.shape[0] == 9 + 2 * gains.torsion_limit + 8
        for _ in range(300):
            fz = rng.uniform(0, 100, 4) + 5 * gains.min_normal_force_n / 4
            tangential = rng.uniform(-1, 1, (4, 2))
            if rng.random() < 0.5:
                tangential = np.sign(tangential)
            forces = np.column_stack([mu * tangential * fz[:, None], fz])
            value = C[:8] @ _corner_wrench(corners, forces)
            assert (value <= 1e-9).all()
            assert (C[-8:] @ _corner_wrench(corners, forces) <= 1e-9).all()
        passed = refused = 0
        scale = np.array([mu, mu, 1.0, hy, hx, mu * (hx + hy)]) * 300.0
        while passed < 40 or refused < 40:
            wrench = rng.uniform(-1, 1, 6) * scale
            wrench[2] = 300.0
            separate = C[:8] @ wrench <= 0
            if not separate.all():
                continue
            if (C[-8:] @ wrench <= u[-8:]).all():
                if passed < 40:
                    assert _made_by_corner_forces(corners, mu, wrench), wrench
                passed += 1
            else:
                if refused < 40:
                    assert not _made_by_corner_forces(corners, mu, wrench), wrench
                refused += 1
        # The outer heel corner carrying nearly the whole load, pushed forward, twisting the wrong
        # way: the separate rows (the yaw torque within the disc's bound) take it, the cone does
        # not, and no corner forces make it.
        heel = np.array([0.3 * mu * 300, 0.0, 300.0, -0.95 * hy * 300, 0.95 * hx * 300, -0.5 * mu * 300 * hy])
        assert _violated(plain, sole.frame, heel) == []
        assert _violated(qp, sole.frame, heel) != []
        assert not _made_by_corner_forces(corners, mu, heel)
    # The standing controller's gains leave it off (its data sets were made without it); the
    # stepping controller's turn it on.
    assert not any(c.contact_wrench_cone for c in plain.formulation.contacts)
    _, a_mask = qp.formulation.sparsity()
    assert not (qp.formulation.A[~a_mask]).any()

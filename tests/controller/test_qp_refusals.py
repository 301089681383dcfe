"""What the QP layer refuses: problems no backend may call solved, weights that leave the
Hessian singular, contacts out of order after a reset, and parts built from numbers that are no
gains, limits or frictions."""

from __future__ import annotations

import numpy as np
import pytest

from controller.backoff import FailureBackoff
from controller.constraints.actuation_limits import ActuationLimits
from controller.gains import gains_for
from controller.posture_pd import PosturePD
from controller.qp_solvers import make_backend
from controller.standing_qp import StandingQP
from controller.tasks.joint_position_limits import JointPositionLimits
from robots import TALOS
from robots.errors import InvalidConfigError
from robots.pinocchio_model import build_pinocchio_model, standing_configuration
from robots.spec import RobotSpec

BACKENDS = ("osqp", "daqp", "qpsolvers:daqp")


def _box(lower: list[float], upper: list[float]) -> tuple[np.ndarray, ...]:
    """min |x - 1|^2 subject to lower <= x <= upper, two variables, rows as inequalities."""
    return np.eye(2), -np.ones(2), np.eye(2), np.array(lower), np.array(upper)


@pytest.mark.parametrize("solver", BACKENDS)
def test_a_backend_solves_a_box_and_refuses_crossed_or_nan_bounds_and_nan_data(solver: str) -> None:
    """OSQP's update() only printed its own check and solved the last problem's bounds (an
    earlier tick's, in a kept workspace), said solved; DAQP dropped a NaN row and said solved;
    qpsolvers read a NaN bound as none."""
    backend = make_backend(solver, 2, 2, np.zeros(2, dtype=bool))
    first = backend.solve(*_box([0.0, 0.0], [0.5, 2.0]))
    assert first.x is not None
    np.testing.assert_allclose(first.x, [0.5, 1.0], atol=1e-3)
    H, g, A, lower, upper = _box([0.0, 0.0], [0.5, 2.0])
    for case in ("crossed", "nan bound", "nan A", "inf g", "past infinity", "equal past infinity"):
        l, u, a, q = lower.copy(), upper.copy(), A.copy(), g.copy()
        if case == "crossed":
            l[1] = 3.0
        elif case == "nan bound":
            u[0] = np.nan
        elif case == "past infinity":  # a state of 1e16 rad/s: OSQP solved the last data, "solved"
            l[0], u[0] = 4e31, np.inf
        elif case == "equal past infinity":
            l[0] = u[0] = -4e31
        elif case == "nan A":
            a[1, 1] = np.nan
        else:
            q[0] = np.inf
        result = backend.solve(H, q, a, l, u)
        assert result.x is None, case
    again = backend.solve(*_box([0.0, 0.0], [0.5, 2.0]))  # the refusals leave nothing behind
    assert again.x is not None
    np.testing.assert_allclose(again.x, [0.5, 1.0], atol=1e-3)


def test_a_weight_of_zero_keeps_the_hessian_definite() -> None:
    """It replaced the regularisation floor: H singular, OSQP and DAQP both solved, their torques
    up to 157 N m apart."""
    qp = StandingQP(TALOS, gains_for("talos"))
    qp.set_weight("posture", 0.0)
    qp.prepare()
    assert np.linalg.eigvalsh(qp.formulation.H).min() > 0


def test_a_reset_puts_every_sole_back_in_the_specs_order() -> None:
    """A contact removed and added again came back last; one removed stayed removed: the next
    episode's problem another one than a fresh controller's."""
    q0 = standing_configuration(TALOS, build_pinocchio_model(TALOS))
    fresh, reused = StandingQP(TALOS, gains_for("talos")), StandingQP(TALOS, gains_for("talos"))
    order = [c.name for c in fresh.formulation.contacts]
    left = reused.formulation.remove_contact(order[0])
    reused.formulation.add_contact(left)
    assert [c.name for c in reused.formulation.contacts] == order[::-1]
    for qp in (fresh, reused):
        qp.reset(q0)
    assert [c.name for c in reused.formulation.contacts] == order
    v = np.zeros(len(q0) - 1)
    np.testing.assert_array_equal(fresh.compute(q0, v).tau, reused.compute(q0, v).tau)
    reused.formulation.remove_contact(order[1])
    reused.reset(q0)
    assert [c.name for c in reused.formulation.contacts] == order


def test_parts_built_from_numbers_that_are_no_gains_or_limits_are_refused() -> None:
    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    cases = [
        (lambda: PosturePD(model, q, -100.0, 1.0), "kp"),
        (lambda: PosturePD(model, q, 100.0, float("nan")), "kd"),  # NaN torques
        (lambda: PosturePD(model, q[:8], 100.0, 1.0), "q_ref"),  # one angle broadcast to every joint
        (lambda: ActuationLimits(-np.ones(32)), "tau_max"),  # crossed rows
        (lambda: FailureBackoff(every_ticks=2.5), "failure_backoff_ticks"),  # type: ignore[arg-type]
        (lambda: FailureBackoff(fallen_fraction=float("nan")), "backoff_below_com_fraction"),  # never fallen
        (lambda: JointPositionLimits(model, period_s=float("inf")), "period_s"),  # NaN bounds
        (lambda: JointPositionLimits(model, max_braking_radps2=float("inf")), "max_braking_radps2"),
    ]
    for build, field in cases:
        with pytest.raises(InvalidConfigError) as refused:
            build()
        assert refused.value.field == field


@pytest.mark.parametrize(
    "field", ["armature_kgm2", "joint_damping_nms", "sole_friction", "pd_kp", "pd_kd", "fall_height_m"]
)
def test_a_robot_spec_number_that_is_nan_or_on_the_wrong_side_is_refused_by_its_name(field: str) -> None:
    """NaN passed the "x <= 0" checks (a NaN armature made every QP fail); a negative damping was
    reported as the armature; the gains and the fall height were not checked."""
    import dataclasses

    for value in (float("nan"), -1.0):
        with pytest.raises(InvalidConfigError) as refused:
            dataclasses.replace(TALOS, **{field: value})
        assert refused.value.field == field
    assert isinstance(dataclasses.replace(TALOS, **{field: getattr(TALOS, field)}), RobotSpec)


def test_a_qpsolvers_solution_off_its_rows_is_no_solution() -> None:
    """qpsolvers' DAQP (its equality reduction) reported x0 = 1 and x0 = 2 found: x0 = 1, off
    the second row by 1."""
    backend = make_backend("qpsolvers:daqp", 2, 2, np.ones(2, dtype=bool))
    rows = np.array([[1.0, 0.0], [1.0, 0.0]])
    result = backend.solve(np.eye(2), np.zeros(2), rows, np.array([1.0, 2.0]), np.array([1.0, 2.0]))
    assert result.x is None
    met = backend.solve(np.eye(2), np.zeros(2), rows, np.array([1.0, 1.0]), np.array([1.0, 1.0]))
    assert met.x is not None
    np.testing.assert_allclose(met.x, [1.0, 0.0], atol=1e-3)


@pytest.mark.filterwarnings("ignore:Converted matrix", "ignore:The default value of raise_error")
def test_qpsolvers_osqp_answers_a_push_without_a_failed_solve() -> None:
    """A residual check scaled per row (0.01 N on a row bounded at 0) threw away OSQP's answers
    that its own tolerance leaves 0.02 off such rows: 3 failed solves, the safe command sent."""
    from robots import load_spec
    from safety_monitor.data.simulate import make_push, simulate_push

    spec = load_spec("talos")
    result, loop = simulate_push(spec, make_push(spec, "abrupt", 241.0, 0.3), duration_s=1.5, solver="qpsolvers:osqp")
    assert not result.fell and loop.counters.solver_failures == 0

"""The plausibility gate's one-comparison path refuses exactly what its bound-by-bound reasons do; the
plugins' state check names the field."""

from __future__ import annotations

import numpy as np

from models.plausibility import StateBounds
from robots import TALOS
from robots.pinocchio_model import build_pinocchio_model, standing_configuration


def test_the_fast_check_and_the_bound_by_bound_reasons_refuse_the_same_states() -> None:
    model = build_pinocchio_model(TALOS)
    bounds = StateBounds(model)
    q0 = standing_configuration(TALOS, model)
    rng = np.random.default_rng(0)
    weight = bounds.weight_n
    refused = 0
    for _ in range(3000):
        q = q0.copy()
        v = np.zeros(model.nv)
        tau = np.zeros(model.nv - 6)
        wrenches = np.zeros((2, 6))
        wrenches[:, 2] = 0.5 * weight
        # One field pushed near or past one of its bounds (scaled so that about half are refused).
        field = rng.integers(5)
        scale = rng.uniform(0.5, 1.5)
        if field == 0:
            k = rng.integers(7, model.nq)
            q[k] = (bounds._q_upper if rng.random() < 0.5 else bounds._q_lower)[k] * scale
        elif field == 1:
            k = rng.integers(model.nv)
            v[k] = rng.choice((-1, 1)) * bounds._v_bound[k] * scale
        elif field == 2:
            k = rng.integers(model.nv - 6)
            tau[k] = rng.choice((-1, 1)) * bounds._tau_bound[k] * scale
        elif field == 3:
            wrenches[rng.integers(2), 2] = bounds._pull_n * scale  # pulling
        else:
            wrenches[:, 2] = 0.5 * bounds._total_n * scale  # the sum of the normal forces
            wrenches[0, rng.choice((0, 1, 3, 4, 5))] = rng.choice((-1, 1)) * 2 * bounds._total_n * rng.uniform(0.5, 1.5)
        fast = bounds.reason(q, v, wrenches, tau)
        assert fast == bounds._explain(q, v, wrenches, tau)
        # The packed form ProcessMonitor's control thread checks: the same answer.
        assert bounds.packed_reason(np.concatenate((q, v, wrenches.ravel(), tau))) == fast
        refused += fast is not None
    assert 1000 < refused < 2500  # both answers exercised
    # The packed intervals are the unpacked ones moved, not merely stricter (_explain has the
    # last word on a refusal, so over-strict intervals would give the same answers, slowly).
    nq, nv = model.nq, model.nv
    start = nq + nv
    moved = np.r_[0:start, start + nv - 6 : start + nv + 6, start : start + nv - 6]
    np.testing.assert_array_equal(bounds._packed_lower, bounds._lower[moved])
    np.testing.assert_array_equal(bounds._packed_upper, bounds._upper[moved])


def test_the_plugins_state_check_names_the_first_bad_field() -> None:
    """``state_arrays_problem``, the reflex's and ProcessMonitor's check: shapes (sole wrenches
    (2, 6) or flat, never transposed), real floating point, and finite values when asked."""
    from models.plausibility import state_arrays_problem

    nq, nv = 7 + 3, 6 + 3
    q, v, w, tau = np.r_[0, 0, 1, 0, 0, 0, 1, 0, 0, 0.0], np.zeros(nv), np.zeros((2, 6)), np.zeros(nv - 6)
    assert state_arrays_problem(q, v, w, tau, nq, nv) is None
    assert state_arrays_problem(q, v, w.ravel(), tau, nq, nv) is None
    assert state_arrays_problem(q, v, w.T, tau, nq, nv) == "bad field sole_wrenches: shape (6, 2), expected (2, 6)"
    assert state_arrays_problem(q[:-1], v, w, tau, nq, nv) == "bad field q: shape (9,), expected (10,)"
    assert state_arrays_problem(q, v, w, tau.astype(int), nq, nv) == (
        "bad field tau: dtype int64, expected real floating point"
    )
    bad = v.copy()
    bad[2] = np.inf
    assert state_arrays_problem(q, bad, w, tau, nq, nv) == "bad field v: a NaN or infinite value"
    assert state_arrays_problem(q, bad, w, tau, nq, nv, finite=False) is None  # left to the worker


def test_a_base_upside_down_on_loaded_soles_is_refused_on_unloaded_soles_it_is_not() -> None:
    """A base tilted past 150 deg cannot stand on both soles: MuJoCo's (w, x, y, z) quaternion
    read as Pinocchio's (x, y, z, w) gives that state (identity read as 180 deg about x). A robot
    on the floor may lie at any angle, and one sole may strike it while the base is turned (only
    both loaded is refused). The one-comparison path, the reasons and the data set's vectorised
    check agree."""
    model = build_pinocchio_model(TALOS)
    bounds = StateBounds(model)
    q0 = standing_configuration(TALOS, model)
    rows: list[tuple[np.ndarray, np.ndarray, bool]] = []
    for tilt_deg in (0.0, 45.0, 91.0, 119.0, 149.0, 151.0, 165.0, 180.0):
        for axis in (np.array([1.0, 0.0, 0.0]), np.array([0.6, 0.8, 0.0])):
            half = np.radians(tilt_deg) / 2
            q = q0.copy()
            q[3:7] = (*(np.sin(half) * axis), np.cos(half))
            for load in ((0.5, 0.5), (0.05, 0.05), (3.0, 0.1)):  # standing, lying, one sole striking
                wrenches = np.zeros((2, 6))
                wrenches[:, 2] = np.array(load) * bounds.weight_n
                v, tau = np.zeros(model.nv), np.zeros(model.nv - 6)
                reason = bounds.reason(q, v, wrenches, tau)
                assert reason == bounds._explain(q, v, wrenches, tau)
                refused = tilt_deg > 150 and load == (0.5, 0.5)
                assert (reason is not None) == refused, (tilt_deg, load, reason)
                if refused:
                    assert reason is not None and "upside down" in reason and "w x y z" in reason
                rows.append((q, wrenches, refused))
    n = len(rows)
    q_all, w_all = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    first = bounds.first_violation(q_all, np.zeros((n, model.nv)), w_all, np.zeros((n, model.nv - 6)))
    assert first is not None and first[0] == next(k for k, r in enumerate(rows) if r[2])
    wxyz = q0.copy()
    wxyz[3:7] = (q0[6], q0[3], q0[4], q0[5])
    standing = np.zeros((2, 6))
    standing[:, 2] = 0.5 * bounds.weight_n
    assert "upside down" in (bounds.reason(wxyz, np.zeros(model.nv), standing, np.zeros(model.nv - 6)) or "")


def test_the_base_speed_and_rate_bounds_are_each_their_own() -> None:
    """25 m/s of base speed is refused, 50 rad/s of base rate passes (falls reach 43 rad/s):
    the two bounds swapped, a real fall went DEGRADED and garbage speeds passed."""
    from models.whole_body import WholeBodyModel

    model = WholeBodyModel(TALOS).model
    bounds = StateBounds(model)
    q = standing_configuration(TALOS, model)
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = bounds.weight_n / 2
    v = np.zeros(model.nv)
    v[0] = 25.0
    assert "implausible v: v[0]" in (bounds.reason(q, v, wrenches, np.zeros(model.nv - 6)) or "")
    v = np.zeros(model.nv)
    v[3] = 50.0
    assert bounds.reason(q, v, wrenches, np.zeros(model.nv - 6)) is None


def _standing(bounds: StateBounds) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    model = build_pinocchio_model(TALOS)
    q = standing_configuration(TALOS, model)
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 0.5 * bounds.weight_n
    return q, np.zeros(model.nv), wrenches, np.zeros(model.nv - 6)


def test_one_sole_pulling_past_its_bound_is_refused_whatever_the_other_carries() -> None:
    """The bound is on the smaller normal force: one sole pulling 3.4 robot weights while the
    other carries the robot's weight is no real contact (the larger force is a plausible one)."""
    bounds = StateBounds(build_pinocchio_model(TALOS))
    q, v, wrenches, tau = _standing(bounds)
    assert bounds.reason(q, v, wrenches, tau) is None
    wrenches[0, 2], wrenches[1, 2] = -3.4 * bounds.weight_n, bounds.weight_n
    assert "pulls past" in (bounds.reason(q, v, wrenches, tau) or "")


def test_the_whole_set_check_refuses_each_bound_at_its_row() -> None:
    """first_violation, the data-set check, on a batch of standing states with one bound broken
    per row: a joint far below its range (only above was tested), a torque past its bound, two
    soles whose normal forces sum past the total bound; the row found is the broken one and its
    reason the per-state one."""
    bounds = StateBounds(build_pinocchio_model(TALOS))
    q, v, wrenches, tau = _standing(bounds)
    n = 6
    qs, vs, ws, taus = np.tile(q, (n, 1)), np.tile(v, (n, 1)), np.tile(wrenches, (n, 1, 1)), np.tile(tau, (n, 1))
    assert bounds.first_violation(qs, vs, ws, taus) is None
    for row, (edit, kind) in enumerate(
        [
            (lambda: qs.__setitem__((1, 12), bounds._q_lower[12] - 1.0), "implausible q"),
            (lambda: taus.__setitem__((2, 3), 1.5 * bounds._tau_bound[3]), "implausible tau"),
            (lambda: ws.__setitem__((3, slice(None), 2), 0.6 * bounds._total_n), "sum to"),
        ],
        start=1,
    ):
        qs[:], taus[:], ws[:] = q, tau, wrenches
        edit()
        found = bounds.first_violation(qs, vs, ws, taus)
        assert found is not None and found[0] == row and kind in found[1], (row, found)


def test_the_config_refuses_a_zero_or_infinite_bound() -> None:
    from models.plausibility import PlausibilityConfig
    from robots.errors import InvalidConfigError

    for value in (0.0, float("inf"), -1.0):
        try:
            PlausibilityConfig(joint_margin_rad=value)
        except InvalidConfigError as err:
            assert err.field == "joint_margin_rad"
        else:
            raise AssertionError(f"joint_margin_rad={value} taken")


def test_a_quaternion_off_unit_norm_by_half_a_percent_is_refused() -> None:
    from models.plausibility import quaternion_problem

    q = np.zeros(7)
    q[6] = 1.0
    assert quaternion_problem(q) is None
    q[6] = 1.005
    assert "norm 1.0050" in (quaternion_problem(q) or "")


def _turned(q0: np.ndarray, tilt_deg: float) -> np.ndarray:
    q = q0.copy()
    half = np.radians(tilt_deg) / 2
    q[3:7] = (np.sin(half), 0.0, 0.0, np.cos(half))
    return q


def test_a_base_turned_over_with_one_sole_loaded_passes_every_path_and_the_quarter_weight_rule_is_pinned() -> None:
    """A fall that ends on one sole with the base past 150 deg (137 deg was seen in the data) is
    real: the rule is on the smaller of the two loads (the larger, as the data set's vectorised
    check could be written, refused it: a real fall DEGRADED, never alarmed), and both soles
    over a quarter of the weight each is where it starts."""
    model = build_pinocchio_model(TALOS)
    bounds = StateBounds(model)
    q0 = standing_configuration(TALOS, model)
    v, tau = np.zeros(model.nv), np.zeros(model.nv - 6)
    rows = []
    for tilt_deg, load in ((151.0, (3.0, 0.1)), (180.0, (0.05, 0.6)), (165.0, (0.24, 0.24))):
        q = _turned(q0, tilt_deg)
        wrenches = np.zeros((2, 6))
        wrenches[:, 2] = np.array(load) * bounds.weight_n
        assert bounds.reason(q, v, wrenches, tau) is None, (tilt_deg, load)
        assert bounds.packed_reason(np.concatenate((q, v, wrenches.ravel(), tau))) is None, (tilt_deg, load)
        rows.append((q, wrenches))
    n = len(rows)
    q_all, w_all = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
    assert bounds.first_violation(q_all, np.zeros((n, model.nv)), w_all, np.zeros((n, model.nv - 6))) is None
    both = np.zeros((2, 6))
    both[:, 2] = 0.26 * bounds.weight_n
    assert "upside down" in (bounds.reason(_turned(q0, 165.0), v, both, tau) or "")
    assert "upside down" in (bounds.packed_reason(np.concatenate((_turned(q0, 165.0), v, both.ravel(), tau))) or "")


def test_the_pull_bound_and_an_unspecified_effort_limit() -> None:
    """A sole may pull to 2.5 m g (sole_pull_weight), no further; a joint whose URDF gives no
    effort (0) has no torque bound, not one of 0 N m (every state with torque on it refused)."""
    model = build_pinocchio_model(TALOS)
    bounds = StateBounds(model)
    q, v, wrenches, tau = _standing(bounds)
    wrenches[0, 2] = -2.4 * bounds.weight_n
    assert bounds.reason(q, v, wrenches, tau) is None
    wrenches[0, 2] = -2.6 * bounds.weight_n
    assert "pulls past" in (bounds.reason(q, v, wrenches, tau) or "")
    unspecified = model.copy()
    effort = unspecified.effortLimit.copy()
    effort[6] = 0.0
    unspecified.effortLimit = effort
    lax = StateBounds(unspecified)
    q, v, wrenches, tau = _standing(lax)
    tau[0] = 50.0
    assert lax.reason(q, v, wrenches, tau) is None

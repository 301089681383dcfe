"""The formulation's stacking: the documented layout, contacts removed and added by name, the
sparsity pattern, and the solver workspace rebuilt on a change only."""

from __future__ import annotations

import numpy as np
import pytest

from controller.formulation import Formulation
from controller.standing_qp import StandingQP
from robots import G1, TALOS, RobotSpec
from robots.errors import InvalidConfigError
from tests.controller.qp_helpers import make_qp, random_state


def test_layout_is_the_documented_one(spec: RobotSpec) -> None:
    qp = make_qp(spec)
    f, nv, nj = qp.formulation, qp.nv, qp.nj
    left, right = (s.frame for s in spec.soles)
    assert f.layout.wrenches == {left: slice(nv, nv + 6), right: slice(nv + 6, nv + 12)}
    assert f.layout.slacks == {"com": slice(nv + 12, nv + 15), "torso": slice(nv + 15, nv + 18)}
    rows = {
        name: (block.rows.start, block.rows.stop)
        for name, block in f.blocks.items()
        if block.rows.stop > block.rows.start
    }
    w = 11 if qp.gains.torsion_limit else 9  # cone 4, normal force 1, CoP 4, torsion 2
    assert rows == {
        "dynamics": (0, 6),
        f"{left}/motion": (6, 12),
        f"{right}/motion": (12, 18),
        "com": (18, 21),
        "torso": (21, 24),
        f"{left}/wrench": (24, 24 + w),
        f"{right}/wrench": (24 + w, 24 + 2 * w),
        "actuation": (24 + 2 * w, 24 + 2 * w + nj),
    }
    assert (qp.n, qp.m) == (nv + 18, 24 + 2 * w + nj)
    assert f.equality.tolist() == [True] * 24 + [False] * (2 * w + nj)


def _rows_and_columns(qp: StandingQP, name: str) -> tuple[np.ndarray, np.ndarray]:
    f = qp.formulation
    rows = np.r_[f.rows(f"{name}/motion").rows, f.rows(f"{name}/wrench").rows]
    columns = np.arange(f.layout.wrenches[name].start, f.layout.wrenches[name].stop)
    return rows, columns


@pytest.mark.parametrize("side", [0, 1], ids=["left", "right"])
def test_removing_a_contact_drops_exactly_its_columns_and_rows(side: int) -> None:
    qp = make_qp(TALOS)
    f = qp.formulation
    name = TALOS.soles[side].frame
    q, v, _ = random_state(qp, np.random.default_rng(6))
    f.update(q, v)
    before = {key: getattr(f, key).copy() for key in ("A", "l", "u", "g", "H", "equality")}
    rows, columns = _rows_and_columns(qp, name)
    removed = qp.remove_contact(name)
    f.update(q, v)
    assert (f.n, f.m) == (before["A"].shape[1] - 6, before["A"].shape[0] - 6 - removed.n_wrench_rows)
    assert name not in f.layout.wrenches and f"{name}/motion" not in f.blocks
    np.testing.assert_array_equal(f.A, np.delete(np.delete(before["A"], rows, axis=0), columns, axis=1))
    for key in ("l", "u", "equality"):
        np.testing.assert_array_equal(getattr(f, key), np.delete(before[key], rows))
    np.testing.assert_array_equal(f.g, np.delete(before["g"], columns))
    np.testing.assert_array_equal(f.H, np.delete(np.delete(before["H"], columns, axis=0), columns, axis=1))
    # Added back, it comes last of its kind: removing and re-adding the last contact restores the QP.
    qp.add_contact(removed)
    f.update(q, v)
    if side == 1:
        for key, value in before.items():
            np.testing.assert_array_equal(getattr(f, key), value)
    else:
        assert list(f.layout.wrenches) == [TALOS.soles[1].frame, name]


def test_contact_names_are_checked() -> None:
    qp = make_qp(TALOS)
    with pytest.raises(InvalidConfigError) as err:
        qp.remove_contact("no_such_sole")
    assert err.value.field == "contact"
    with pytest.raises(InvalidConfigError):
        qp.add_contact(qp.formulation.contacts[0])  # already active


def test_the_solver_is_set_up_again_on_a_contact_change_only() -> None:
    qp = make_qp(TALOS)
    q, v = qp.q_ref, np.zeros(qp.nv)
    first = qp.compute(q, v)
    backend = qp.backend
    assert qp.compute(q, v).solved and qp.backend is backend  # the workspace is kept tick to tick
    right = qp.remove_contact(TALOS.soles[1].frame)
    single = qp.compute(q, v)
    assert qp.backend is not backend and qp.backend._a_rows.max() < qp.m  # type: ignore[attr-defined]
    assert single.solved and np.isfinite(single.tau).all()
    one_foot = qp.backend
    qp.compute(q, v)
    assert qp.backend is one_foot
    qp.add_contact(right)
    again = qp.compute(q, v)
    assert qp.backend is not one_foot and again.solved
    np.testing.assert_allclose(again.tau, first.tau, rtol=1e-3, atol=0.5)


def _pattern(qp: StandingQP) -> np.ndarray:
    backend = qp.backend
    mask = np.zeros((qp.m, qp.n), dtype=bool)
    mask[backend._a_rows, backend._a_cols] = True  # type: ignore[attr-defined]
    return mask


@pytest.mark.parametrize("drop", [None, 0, 1], ids=["both", "no-left", "no-right"])
@pytest.mark.parametrize("spec", [TALOS, G1], ids=["talos", "g1"])
def test_sparsity_pattern_holds_every_non_zero_at_random_states(spec: RobotSpec, drop: int | None) -> None:
    """OSQP is handed only the pattern's entries: any other non-zero would be dropped silently."""
    qp = make_qp(spec)
    if drop is not None:
        qp.remove_contact(spec.soles[drop].frame)
        qp.compute(qp.q_ref, np.zeros(qp.nv))  # the workspace follows the new size
    f, mask = qp.formulation, _pattern(qp)
    h_pattern, a_pattern = f.sparsity()
    np.testing.assert_array_equal(a_pattern, mask)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, v, _ = random_state(qp, rng, spread=1.0)
        f.update(q, v)
        assert not f.A[~mask].any()
        assert not f.H[~h_pattern].any()
    # Structural, not incidental: most of the mask is used at a generic state.
    assert (f.A[mask] != 0).mean() > 0.9


def _arrays(qp: StandingQP) -> dict[str, np.ndarray]:
    f = qp.formulation
    return {key: getattr(f, key).copy() for key in ("A", "l", "u", "g", "H", "equality")}


@pytest.mark.parametrize("side", [0, 1], ids=["left", "right"])
def test_a_change_in_one_rebuild_is_the_edits_one_by_one(side: int) -> None:
    """A lift-off (a contact for a frame task) and a touchdown (the task for the contact), each
    in one rebuild, give the arrays of the same edits made one at a time, to the bit."""
    from controller.tasks import FrameTask

    one, each = make_qp(TALOS), make_qp(TALOS)
    name = TALOS.soles[side].frame
    q, v, _ = random_state(one, np.random.default_rng(7))
    tasks = [FrameTask(qp.model.getFrameId(name), 10.0, 100.0, 20.0, name="swing") for qp in (one, each)]
    revision = one.formulation.revision
    (contact,) = one.formulation.change(remove=(name,), add=(tasks[0],))
    assert one.formulation.revision == revision + 1  # one rebuild
    each_contact = each.formulation.remove_contact(name)
    each.formulation.add_task(tasks[1])
    for qp in (one, each):
        qp.formulation.update(q, v)
    assert [c.name for c in one.formulation.contacts] == [c.name for c in each.formulation.contacts]
    assert [t.name for t in one.formulation.tasks] == [t.name for t in each.formulation.tasks]
    for key, value in _arrays(each).items():
        np.testing.assert_array_equal(_arrays(one)[key], value, err_msg=key)
    assert contact.name == name
    removed = one.formulation.change(remove=("swing",), add=(contact,))
    assert removed == [tasks[0]]
    each.formulation.remove_task("swing")
    each.formulation.add_contact(each_contact)
    for qp in (one, each):
        qp.formulation.update(q, v)
    assert [c.name for c in one.formulation.contacts] == [c.name for c in each.formulation.contacts]
    for key, value in _arrays(each).items():
        np.testing.assert_array_equal(_arrays(one)[key], value, err_msg=key)


@pytest.mark.parametrize(
    ("remove", "add", "field"),
    [
        (("no_such_part",), (), "remove"),
        (("com", "com"), (), "remove"),
        ("com", (), "remove"),  # a string is no sequence of names
        ((), ("the left sole again",), "contact"),
        ((), ("a task of the name com",), "task"),
        ((), ("not a part",), "task"),
    ],
)
def test_a_change_refused_leaves_the_formulation_as_it_was(remove: object, add: tuple[str, ...], field: str) -> None:
    from controller.tasks import FrameTask

    qp = make_qp(TALOS)
    f = qp.formulation
    left = TALOS.soles[0].frame
    parts: dict[str, object] = {
        "the left sole again": f.contact(left),
        "a task of the name com": FrameTask(qp.model.getFrameId(left), 1.0, 1.0, 1.0, name="com"),
        "not a part": object(),
    }
    before = (f.contacts, f.tasks, f.revision, _arrays(qp))
    with pytest.raises(InvalidConfigError) as err:
        f.change(remove=remove, add=[parts[a] for a in add])  # type: ignore[arg-type]
    assert err.value.field == field
    assert (f.contacts, f.tasks, f.revision) == before[:3]
    for key, value in before[3].items():
        np.testing.assert_array_equal(_arrays(qp)[key], value)


def test_a_restore_and_a_step_rebuild_once() -> None:
    """The standing QP's sole release and restore, and the stepping controller's lift-off and
    touchdown, each rebuild the formulation once (a restore took four, a switch two)."""
    from controller.step_fallback import StepFallback
    from safety_monitor.data.calibration import threshold_n
    from safety_monitor.data.simulate import make_push, simulate_push
    from safety_monitor.scenarios.parallel import OnsetTrigger

    qp = make_qp(TALOS)
    left = TALOS.soles[0].frame
    q = qp.q_ref.copy()
    q[2] += 0.03
    revision = qp.formulation.revision
    qp.release_sole(left, q)
    assert qp.formulation.revision == revision + 1
    qp.restore_sole(left, q)
    assert qp.formulation.revision == revision + 2
    assert [c.name for c in qp.formulation.contacts] == [s.frame for s in TALOS.soles]  # the spec's order
    assert not any(t.name.startswith("hold") for t in qp.formulation.tasks)

    step = StepFallback(G1)
    formulation = step.controller.formulation
    command, bumps = step.command, []

    def counted(tick):  # type: ignore[no-untyped-def]
        before = formulation.revision
        out = command(tick)
        bumps.append(formulation.revision - before)
        return out

    step.command = counted  # type: ignore[method-assign]
    push = make_push(G1, "abrupt", 1.3 * threshold_n("g1", "abrupt", 0.0), 1.0, 0.0)
    simulate_push(G1, push, duration_s=2.5, plugins=(OnsetTrigger(push.start_s),), fallback=step)
    assert len(step.steps) >= 1 and len(step.touchdowns_s) >= 1
    assert sorted(set(bumps)) == [0, 1]  # every switch one rebuild
    assert bumps.count(1) == len(step.steps) + len(step.touchdowns_s)


def _fresh_stacking(f: Formulation, q: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
    """The arrays a formulation stacked anew from ``f``'s parts gives at (q, v)."""
    fresh = Formulation(f.model, f.constraints, f.contacts, f.tasks)
    fresh.update(q, v)
    return {key: getattr(fresh, key) for key in ("A", "l", "u", "g", "H", "equality")}


def test_a_switch_back_takes_the_kept_arrays_which_a_fresh_stacking_gives() -> None:
    """A part set seen before is taken from the kept stackings (the same arrays, no rebuild),
    and after the tick's update they are what stacking those parts anew gives, to the bit: after
    ticks of other part sets, with a task's weight set and a contact's minimum force changed
    while it was out of the problem."""
    from controller.step_fallback import StepFallback

    step = StepFallback(G1)  # its warm-up stacked both single supports and both orders
    f = step.controller.formulation
    rng = np.random.default_rng(3)
    states = [random_state(step.controller, rng)[:2] for _ in range(4)]
    left = G1.soles[0].frame
    swing = step._swing_tasks[left]
    f.update(*states[0])
    (contact,) = f.change(remove=(left,), add=(swing,))
    single = f.A
    f.update(*states[1])
    contact.min_normal_force_n += 7.0  # a constant of the contact, changed while it is out
    f.change(remove=(swing.name,), add=(contact,))
    f.set_weight("com", 2.5 * f.tasks[0].weight)  # while the single support is kept
    f.update(*states[2])
    for key, value in _fresh_stacking(f, *states[2]).items():
        np.testing.assert_array_equal(getattr(f, key), value, err_msg=key)
    assert f.rows(f"{left}/wrench").l[8] == contact.min_normal_force_n
    f.change(remove=(left,), add=(swing,))
    assert f.A is single  # taken, not stacked again
    f.update(*states[3])
    for key, value in _fresh_stacking(f, *states[3]).items():
        np.testing.assert_array_equal(getattr(f, key), value, err_msg=key)


def test_a_change_names_a_lone_part_and_a_part_added_twice() -> None:
    """One part given as ``add`` (not a sequence of them) and the same part twice in ``add`` are
    refused by the field and kind, the formulation unchanged (the first raised a TypeError, the
    second a name clash that listed the constraints)."""
    from controller.tasks import FrameTask

    qp = make_qp(TALOS)
    f = qp.formulation
    left = TALOS.soles[0].frame
    swing = FrameTask(qp.model.getFrameId(left), 1.0, 1.0, 1.0, name="swing")
    before = (f.contacts, f.tasks, f.revision, _arrays(qp))
    for add, field, words in (
        (swing, "add", "add must be a sequence of parts, got one FrameTask 'swing'"),
        ((swing, swing), "task", "task 'swing' is added twice"),
    ):
        with pytest.raises(InvalidConfigError, match=words) as err:
            f.change(remove=(left,), add=add)  # type: ignore[arg-type]
        assert err.value.field == field
        assert (f.contacts, f.tasks, f.revision) == before[:3]
        for key, value in before[3].items():
            np.testing.assert_array_equal(_arrays(qp)[key], value)

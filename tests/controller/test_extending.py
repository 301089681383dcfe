"""What a user extending the controller meets: tasks added, replaced and reweighted, gains and
arguments checked by name, a glitched state that costs one tick, and a loop that never sends a
bad command (from a new user's trial of controller/)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller.gains import StandingGains, gains_for
from controller.interface import ControlOutput
from controller.layout import VariableLayout, Weight
from controller.loop import ControlLoop
from controller.plugins import Tick
from controller.qp_solvers import DaqpBackend, OsqpBackend
from controller.standing_qp import StandingQP
from controller.tasks import FrameTask, PostureTask, Task
from robots import G1, TALOS
from robots.errors import InvalidConfigError
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from tests.controller.qp_helpers import make_qp


def _loop(controller: StandingQP | None = None, **kwargs) -> ControlLoop:  # type: ignore[no-untyped-def]
    controller = controller or StandingQP(TALOS, gains_for("talos"))
    loop = ControlLoop(build_scene(TALOS), controller, **kwargs)
    loop.reset(standing_configuration(TALOS, controller.model))
    return loop


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_one_glitched_state_costs_one_tick(solver: str) -> None:
    qp = StandingQP(TALOS, gains_for("talos"), solver=solver)
    q0 = standing_configuration(TALOS, qp.model)
    qp.reset(q0)
    v = np.zeros(qp.nv)
    assert qp.compute(q0, v).solved
    glitch = v.copy()
    glitch[3] = np.nan
    assert not qp.compute(q0, glitch).solved
    # OSQP warm-started from the NaN iterate failed every later solve (0 of 200) before.
    assert all(qp.compute(q0, v).solved for _ in range(20))
    # A NaN joint angle reaches the constraint matrix: the restart waits for the next tick's A
    # (restarted at once, z = A x was NaN again and the next solve failed too).
    bad_q = q0.copy()
    bad_q[10] = np.nan
    assert not qp.compute(bad_q, v).solved
    assert qp.compute(q0, v).solved
    assert not qp.compute(bad_q, v).solved
    qp.reset(q0)
    assert qp.compute(q0, v).solved  # the next episode's first solve


def test_an_episode_on_a_reused_loop_repeats_the_first() -> None:
    """OSQP's warm start and adapted step size were carried into the next episode (5.9e-5 rad
    apart within a second of a push); reset starts every workspace as a fresh one."""
    loop = _loop()
    torso = loop.scene.model.body(TALOS.torso_link).id
    push = np.array([150.0, 0.0, 0.0])

    def disturbance(t: float) -> tuple[int, np.ndarray] | None:
        return (torso, push) if 0.1 <= t < 0.2 else None

    q0 = standing_configuration(TALOS, loop.controller.model)
    runs = []
    for _ in range(2):
        loop.reset(q0)
        loop.run(0.5, disturbance)
        runs.append(loop.data.qpos.copy())
    fresh = _loop()
    fresh.run(0.5, disturbance)
    np.testing.assert_array_equal(runs[1], runs[0])
    np.testing.assert_array_equal(fresh.data.qpos, runs[0])


def _hand_task(qp: StandingQP, side: str) -> FrameTask:
    frame = qp.model.getFrameId(f"arm_{side}_7_link")
    task = FrameTask(frame, 1.0, 10.0, 5.0, name="hand")
    task.position_ref = qp.data.oMf[frame].translation + np.array([0.05, 0.0, 0.0])
    task.rotation_ref = qp.data.oMf[frame].rotation.copy()
    return task


def test_a_task_replaced_under_its_name_gets_its_own_workspace() -> None:
    """The workspaces were keyed by names: a right-arm "hand" task after a left-arm one was
    solved on the left arm's sparsity (its rows missed by 22)."""
    qp = make_qp(TALOS)
    q, v = qp.q_ref, np.zeros(qp.nv)
    f = qp.formulation
    f.add_task(_hand_task(qp, "left"))
    assert qp.compute(q, v).solved
    left = qp.backend
    f.remove_task("hand")
    f.add_task(_hand_task(qp, "right"))
    assert qp.compute(q, v).solved
    assert qp.backend is not left
    x = DaqpBackend(f.equality).solve(f.H, f.g, f.A, f.l, f.u).x
    rows = f.rows("hand")
    osqp_x = qp.backend.solve(f.H, f.g, f.A, f.l, f.u).x
    assert x is not None and osqp_x is not None
    # The task's equality rows hold in the workspace's solution and in DAQP's, an independent
    # solver given the same stacked problem (whose rows the old workspace missed).
    assert np.abs(rows.A @ osqp_x - rows.l).max() < 1e-3
    assert np.abs(rows.A @ x - rows.l).max() < 1e-6


def test_a_weight_is_changed_in_the_task_and_the_hessian_together() -> None:
    qp = make_qp(TALOS)
    with pytest.raises(InvalidConfigError) as refused:
        qp.posture_task.weight = 0.1  # the gradient would have read it, the Hessian not
    assert refused.value.field == "weight"
    qp.set_weight("posture", 0.1)
    joints = slice(6, qp.nv)
    assert qp.posture_task.weight == 0.1
    np.testing.assert_array_equal(np.diag(qp.formulation.H)[joints], 0.1)
    assert qp.compute(qp.q_ref, np.zeros(qp.nv)).solved
    for bad in (float("nan"), -1.0, "1"):
        with pytest.raises(InvalidConfigError) as refused:
            qp.set_weight("posture", bad)  # type: ignore[arg-type]
        assert refused.value.field == "weight"
    assert qp.posture_task.weight == 0.1


def test_two_tasks_on_the_same_columns_add_up() -> None:
    """A second posture task (the README's "extending it" path): the Hessian kept the last task's
    weight and the gradient the last task's pull, so the first task's weight changed nothing.
    Now the two costs add: the QP is the one of a single posture task of their summed weight
    pulling to the weighted mean of their references."""
    qp, single = (StandingQP(TALOS, gains_for("talos"), solver="daqp") for _ in range(2))
    q0 = standing_configuration(TALOS, qp.model)
    qp.reset(q0)
    single.reset(q0)
    posture = qp.posture_task
    second = PostureTask(3e-3, posture.kp, posture.kd, qp.model.nq, name="posture2")
    second.q_ref = q0.copy()
    qp.formulation.add_task(second)
    joints = slice(6, qp.nv)
    first = posture.weight
    np.testing.assert_allclose(np.diag(qp.formulation.H)[joints], first + 3e-3)
    single.set_weight("posture", first + 3e-3)
    q = q0.copy()
    q[7:] += 0.05
    v = np.zeros(qp.nv)
    np.testing.assert_allclose(qp.compute(q, v).tau, single.compute(q, v).tau, atol=1e-6)
    before = qp.compute(q, v).tau
    qp.set_weight("posture", 1.0)  # the first task's weight now moves the torques
    assert np.abs(qp.compute(q, v).tau - before).max() > 1.0


def test_a_frame_the_robot_lacks_is_refused_when_the_task_is_added() -> None:
    qp = make_qp(TALOS)
    missing = qp.model.getFrameId("left_hand")  # Pinocchio: nframes for a name it lacks
    assert missing == qp.model.nframes
    with pytest.raises(InvalidConfigError) as refused:
        qp.formulation.add_task(FrameTask(missing, 1.0, 10.0, 5.0, name="hand"))
    assert refused.value.field == "frame_id"
    for bad in ("arm_left_7_link", 2.0, True):
        with pytest.raises(InvalidConfigError) as refused:
            FrameTask(bad, 1.0, 10.0, 5.0, name="hand")  # type: ignore[arg-type]
        assert refused.value.field == "frame_id"
    assert [t.name for t in qp.formulation.tasks] == ["com", "torso", "posture", "wrench"]


def test_parts_that_are_not_parts_are_refused_when_added() -> None:
    qp = make_qp(TALOS)
    f = qp.formulation
    with pytest.raises(InvalidConfigError) as refused:
        f.add_contact(TALOS.soles[0].frame)  # type: ignore[arg-type]
    assert refused.value.field == "contact"
    with pytest.raises(InvalidConfigError) as refused:
        f.add_task(PostureTask(1e-3, 30.0, 10.0, nq=5, name="posture2"))  # broadcast error at the tick before
    assert refused.value.field == "q_ref"

    class HoldsReference(Task):  # a user's task with a reference of its own named q_ref: no posture
        def __init__(self) -> None:
            super().__init__("mine", 1.0)
            self.q_ref = np.zeros(7)
            self.frame_id = [1, 2]  # frames of its own, not one frame id

        def weights(self, layout: VariableLayout) -> list[Weight]:
            return []

        def update(self, terms: object, rows: object, gradient: np.ndarray, layout: VariableLayout) -> None:
            return None

    f.add_task(HoldsReference())
    assert qp.compute(qp.q_ref, np.zeros(qp.nv)).solved


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("torso_kp", float("nan")),  # every solve failed, the robot collapsed on the safe command
        ("com_height_kp", float("nan")),
        ("posture_kd", float("inf")),
        ("com_weight", float("inf")),
        ("friction", float("inf")),
        ("torso_kd", -20.0),  # the robot fell
        ("com_height_kd", -20.0),
        ("min_normal_force_n", -50.0),  # the soles could pull on the ground
        ("posture_weight", -1.0),
        ("torsion_limit", "no"),  # read as True
        ("contact_wrench_cone", "no"),
        ("dcm_gain", "3"),  # a bare TypeError
        ("foot_kd", None),
        pytest.param("rate_hz", 10**400, id="rate_hz-huge"),  # OverflowError, no field named
        pytest.param("com_weight", 10**400, id="com_weight-huge"),
    ],
)
def test_standing_gains_refuse_by_name(field: str, value: object) -> None:
    with pytest.raises(InvalidConfigError) as refused:
        StandingGains(**{field: value})  # type: ignore[arg-type]
    assert refused.value.field == field


def test_a_zmp_margin_past_half_a_sole_is_refused_for_the_robot() -> None:
    """0.2 m inverted the support box and the robot fell."""
    with pytest.raises(InvalidConfigError) as refused:
        StandingQP(TALOS, dataclasses.replace(gains_for("talos"), zmp_margin_m=0.2))
    assert refused.value.field == "zmp_margin_m"
    assert StandingGains(zmp_margin_m=np.float64(0.01)).zmp_margin_m == 0.01  # NumPy numbers are numbers


def test_the_standing_qp_refuses_its_arguments_by_name() -> None:
    for kwargs, field in (
        ({"spec": "talos"}, "spec"),
        ({"gains": None}, "gains"),
        ({"gains": "talos"}, "gains"),
        ({"solver": None}, "solver"),
        ({"solver": "no-such-solver"}, "solver"),
    ):
        arguments = {"spec": TALOS, "gains": gains_for("talos"), **kwargs}
        with pytest.raises(InvalidConfigError) as refused:
            StandingQP(**arguments)  # type: ignore[arg-type]
        assert refused.value.field == field, kwargs
    qp = make_qp(TALOS)
    for value in (np.zeros(2), [0.0, 0.0, np.nan]):
        with pytest.raises(InvalidConfigError) as refused:
            qp.com_ref = value
        assert refused.value.field == "com_ref"
    with pytest.raises(InvalidConfigError) as refused:
        qp.reset(qp.q_ref[:-1])
    assert refused.value.field == "q_ref"
    qp.remove_contact(TALOS.soles[0].frame)
    with pytest.raises(InvalidConfigError) as refused:
        qp.remove_contact(TALOS.soles[1].frame)  # then set_support divided by nothing
    assert refused.value.field == "contact"


def test_the_solver_set_on_a_built_controller_applies_to_every_workspace() -> None:
    qp = make_qp(TALOS)
    sole = qp.remove_contact(TALOS.soles[0].frame)
    qp.prepare()
    qp.add_contact(sole)
    qp.solver = "daqp"
    assert isinstance(qp.backend, DaqpBackend)
    qp.remove_contact(TALOS.soles[0].frame)
    qp.prepare()
    assert isinstance(qp.backend, DaqpBackend)  # not the kept OSQP workspace of that contact set
    with pytest.raises(InvalidConfigError):
        qp.solver = "no-such-solver"
    assert qp.solver == "daqp" and isinstance(qp.backend, DaqpBackend)
    qp.solver = "osqp"
    assert isinstance(qp.backend, OsqpBackend)


class NanSolved:
    """A controller that says solved and returns NaN torques."""

    def __init__(self, inner: StandingQP) -> None:
        self.inner = inner
        self.rate_hz, self.model, self.nv, self.nj = inner.rate_hz, inner.model, inner.nv, inner.nj

    def reset(self, q_ref: np.ndarray) -> None:
        self.inner.reset(q_ref)

    def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
        return self.inner.compute(q, v)._replace(tau=np.full(self.nj, np.nan))


class Replacer:
    """Replaces the command without override_command, with the wrong shape."""

    name = "replacer"

    def on_tick(self, tick: Tick) -> None:
        tick.command = np.zeros(3)


class HalfDone:
    """Overrides the command with zero torques, then raises."""

    name = "half"

    def on_tick(self, tick: Tick) -> None:
        tick.override_command(self.name, np.zeros_like(tick.command))
        tick.raise_alarm(self.name, "half done")
        raise RuntimeError("after the override")


def test_a_bad_command_is_never_sent() -> None:
    """NaN torques said solved (MuJoCo zeroed them: a limp robot, no failure counted) and a
    replaced command of the wrong shape (a crash in the loop) give the safe command, counted."""
    loop = _loop(NanSolved(StandingQP(TALOS, gains_for("talos"))))
    loop.run(0.1)
    assert loop.counters.bad_commands == 50
    assert set(loop.record.command_source) == {"safe"}
    assert np.isfinite(loop.data.ctrl).all() and np.abs(loop.data.ctrl).max() > 1.0  # gravity held
    loop = _loop(plugins=(Replacer(),))
    loop.run(0.1)
    assert loop.counters.bad_commands == 50 and "command" in loop.counters.errors


def test_a_plugin_that_raises_has_its_effects_on_the_tick_undone() -> None:
    """Its zero torques were applied on every tick before (the robot fell, source "half")."""
    loop = _loop(plugins=(HalfDone(),))
    loop.run(0.2)
    assert loop.counters.plugin_errors == {"half": 100}
    assert set(loop.record.command_source) == {"controller"}
    assert loop.alarm is None
    assert loop.record.com_height_m[-1] > 0.85


def test_the_safe_command_of_a_nan_state_holds_the_last_command() -> None:
    loop = _loop()
    loop.run(0.02)
    q = loop.reader.configuration(loop.data)
    v = np.full(loop.controller.nv, np.nan)
    np.testing.assert_array_equal(loop.safe_command(q, v), loop._command)


def test_the_loop_refuses_its_arguments_by_name() -> None:
    scene = build_scene(TALOS)
    qp = StandingQP(TALOS, gains_for("talos"))
    with pytest.raises(InvalidConfigError) as refused:
        ControlLoop(scene, StandingQP(G1, gains_for("g1")))  # refused on reset before, naming v
    assert refused.value.field == "controller" and "g1" in str(refused.value)
    for kwargs, field in (
        ({"plugins": Replacer()}, "plugins"),
        ({"plugins": (None,)}, "plugins"),
        ({"safe_damping_nms": float("nan")}, "safe_damping_nms"),
        ({"safe_damping_nms": -1.0}, "safe_damping_nms"),
        ({"backoff_below_com_fraction": -0.5}, "backoff_below_com_fraction"),
        ({"backoff_below_com_fraction": float("nan")}, "backoff_below_com_fraction"),
        ({"failure_backoff_ticks": 2.5}, "failure_backoff_ticks"),
        ({"failure_backoff_ticks": "50"}, "failure_backoff_ticks"),
        ({"gc_period_ticks": "x"}, "gc_period_ticks"),
    ):
        with pytest.raises(InvalidConfigError) as refused:
            ControlLoop(scene, qp, **kwargs)  # type: ignore[arg-type]
        assert refused.value.field == field, kwargs
    for scene_arg, controller_arg, field in ((TALOS, qp, "scene"), (scene, None, "controller")):
        with pytest.raises(InvalidConfigError) as refused:
            ControlLoop(scene_arg, controller_arg)  # type: ignore[arg-type]
        assert refused.value.field == field
    loop = ControlLoop(scene, qp)
    with pytest.raises(InvalidConfigError) as refused:
        loop.run(0.1)  # ran with zero references before
    assert refused.value.field == "reset"


def test_fresh_parts_of_one_structure_share_a_workspace() -> None:
    """A task made anew per switch (same name, same frame) got a new OSQP workspace each time
    when workspaces were keyed by the parts' identity: 31 kept after 30 switches, each first
    tick a setup. Keyed by structure, the two structures keep two."""
    qp = make_qp(TALOS)
    q, v = qp.q_ref, np.zeros(qp.nv)
    for _ in range(20):
        qp.formulation.add_task(_hand_task(qp, "left"))
        assert qp.compute(q, v).solved
        qp.formulation.remove_task("hand")
        assert qp.compute(q, v).solved
    assert len(qp._backends) == 2 and len(qp._recent) <= 16


def test_a_controller_giving_a_list_and_numpy_switches_are_taken() -> None:
    class ListTorques(NanSolved):
        def compute(self, q: np.ndarray, v: np.ndarray) -> ControlOutput:
            return self.inner.compute(q, v)._replace(tau=self.inner.compute(q, v).tau.tolist())

    loop = _loop(ListTorques(StandingQP(TALOS, gains_for("talos"))))
    loop.run(0.05)
    assert loop.counters.bad_commands == 0 and set(loop.record.command_source) == {"controller"}
    assert StandingGains(torsion_limit=np.bool_(True)).torsion_limit
    qp = StandingQP(TALOS, StandingGains(torsion_limit=np.bool_(True)))
    assert all(c.torsion_limit is True for c in qp.formulation.contacts)


def test_step_before_reset_is_refused_too() -> None:
    loop = ControlLoop(build_scene(TALOS), StandingQP(TALOS, gains_for("talos")))
    with pytest.raises(InvalidConfigError) as refused:
        loop.step()
    assert refused.value.field == "reset"


def test_a_sole_contact_replaced_by_the_user_is_kept_and_a_contact_that_is_no_sole_refused() -> None:
    """restore_sole and reset put the spec's own contacts back: a sole re-added with another
    friction (mu 0.2 on a slippery floor) came back at 0.5, and a contact that is no sole was
    dropped (the support then raised a KeyError on it)."""
    from controller.contacts.sole_contact import SoleContact
    from controller.standing_qp import sole_contact

    qp = make_qp(TALOS)
    left, right = (sole.frame for sole in TALOS.soles)
    slippery = sole_contact(qp.model, TALOS.soles[1], dataclasses.replace(gains_for("talos"), friction=0.2))
    qp.remove_contact(right)
    qp.add_contact(slippery)
    qp.release_sole(left, qp.q_ref)
    qp.restore_sole(left, qp.q_ref)
    qp.reset(qp.q_ref)
    assert qp.formulation.contact(right) is slippery
    hand = SoleContact("left hand", qp.model.getFrameId("gripper_left_base_link"), 0.1, 0.1, 0.5, 0.9, 5.0, 10.0)
    with pytest.raises(InvalidConfigError, match="none of the soles") as refused:
        qp.add_contact(hand)
    assert refused.value.field == "contact"
    qp.release_sole(left, qp.q_ref)
    with pytest.raises(InvalidConfigError, match="restore_sole"):
        qp.add_contact(sole_contact(qp.model, TALOS.soles[0], gains_for("talos")))


def test_a_configuration_with_a_scaled_quaternion_or_a_joint_past_its_range_is_refused() -> None:
    """A reference's base quaternion of norm 1.5 gave a torso reference that is no rotation (det
    6.6) and torques 160 N m off the same physical state's; a knee reference of 50 rad was taken."""
    qp = make_qp(TALOS)
    scaled = qp.q_ref.copy()
    scaled[3:7] *= 1.5
    knee = qp.q_ref.copy()
    knee[7 + 3] = 50.0
    for q, text in ((scaled, "norm 1.5"), (knee, "leg_left_4_joint at 50 rad is outside its range")):
        with pytest.raises(InvalidConfigError, match=text):
            qp.reset(q)
    # A measured configuration (set_support, the soles' clearance: per-tick calls of the plugins
    # and fallbacks) is normalised rather than refused: the support of the unit quaternion's.
    box = qp.support_box.copy()
    qp.set_support(scaled)
    np.testing.assert_allclose(qp.support_box, box, atol=1e-12)


def test_parts_with_numbers_that_are_not_numbers_are_refused_by_name() -> None:
    from controller.constraints.actuation_limits import ActuationLimits
    from controller.constraints.floating_base_dynamics import FloatingBaseDynamics
    from controller.contacts.sole_contact import SoleContact
    from controller.formulation import Formulation
    from controller.tasks.joint_position_limits import JointPositionLimits

    qp = make_qp(TALOS)
    frame = qp.model.getFrameId(TALOS.soles[0].frame)
    good = {"length_m": 0.2, "width_m": 0.1, "friction": 0.5, "cop_margin": 0.9}
    for field, value in (("friction", True), ("length_m", True), ("length_m", "0.2"), ("width_m", 10**400)):
        with pytest.raises(InvalidConfigError) as refused:
            SoleContact("sole", frame, **{**good, field: value}, min_normal_force_n=5.0, kd=10.0)  # type: ignore[arg-type]
        assert refused.value.field == field
    with pytest.raises(InvalidConfigError) as refused:
        SoleContact(None, frame, **good, min_normal_force_n=5.0, kd=10.0)  # type: ignore[arg-type]
    assert refused.value.field == "name"
    with pytest.raises(InvalidConfigError) as refused:
        SoleContact("sole", frame, **good, min_normal_force_n=5.0, kd=10.0, contact_wrench_cone="yes")  # type: ignore[arg-type]
    assert refused.value.field == "contact_wrench_cone"
    with pytest.raises(InvalidConfigError) as refused:
        JointPositionLimits(qp.model, period_s=True)  # type: ignore[arg-type]
    assert refused.value.field == "period_s"
    with pytest.raises(InvalidConfigError) as refused:
        ActuationLimits(np.ones(qp.nj, dtype=bool))
    assert refused.value.field == "tau_max"
    for torques in (np.array([1000.0]), np.full(5, 1000.0)):  # one broadcast to every joint; five failed later
        with pytest.raises(InvalidConfigError, match="the model 32 joints") as refused:
            Formulation(qp.model, (FloatingBaseDynamics(), ActuationLimits(torques)), qp.formulation.contacts, [])
        assert refused.value.field == "tau_max"


def test_the_gains_are_read_only() -> None:
    """Assigned, a new set took effect in part: the rate and the ZMP margin read live, the tasks
    and the joint-limit period kept theirs (and a margin the constructor refuses got in)."""
    qp = make_qp(TALOS)
    with pytest.raises(AttributeError):
        qp.gains = dataclasses.replace(qp.gains, rate_hz=1000.0)  # type: ignore[misc]

"""Stepping: the swing-foot task's rows, the swing path, the step plan, and a step that saves a fall."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller.standing_qp import StandingQP
from controller.step_plan import Foot, StepLimits, _miss_m, plan_step, predicted_capture_point
from controller.swing_trajectory import SwingTrajectory
from controller.tasks.frame_task import FrameTask
from robots import TALOS
from robots.errors import InvalidConfigError
from tests.controller.qp_helpers import make_qp, random_state, second_difference

LIMITS = StepLimits(max_forward_m=0.45, max_backward_m=0.35, min_width_m=0.17, max_width_m=0.50)
LEFT = Foot("left", np.array([0.0, 0.085]), 0.0, 0.20, 0.13, 1.0, 450.0)
RIGHT = Foot("right", np.array([0.0, -0.085]), 0.0, 0.20, 0.13, -1.0, 440.0)


@pytest.fixture(scope="module")
def qp() -> StandingQP:
    return make_qp(TALOS)


def test_frame_task_rows_are_the_sole_acceleration(qp: StandingQP) -> None:
    """J v is the sole's velocity (linear, angular) and J dv + drift its acceleration, against
    finite differences of its placement along q(t) = q (+) (v t + dv t^2 / 2)."""
    model, f = qp.model, qp.formulation
    contact = f.contacts[0]
    task = FrameTask(contact.frame_id, 10.0, 0.0, 0.0, name="swing")
    f.remove_contact(contact.name)
    f.add_task(task)
    data = model.createData()

    def placement(q: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[contact.frame_id].copy()

    def pose(q: np.ndarray, start: pin.SE3) -> np.ndarray:  # position, and rotation since start
        now = placement(q)
        return np.concatenate([now.translation, pin.log3(now.rotation @ start.rotation.T)])

    rng = np.random.default_rng(5)
    try:
        for _ in range(5):
            q, v, dv = random_state(qp, rng)
            f.update(q, v)
            rows = f.rows(task.name)
            J = rows.A[:, f.layout.dv]
            drift = -rows.l  # kp = kd = 0 and zero references: the target is -drift
            start = placement(q)
            velocity, acceleration = second_difference(model, (q, v, dv), lambda x, s=start: pose(x, s))
            np.testing.assert_allclose(J @ v, velocity, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(J @ dv + drift, acceleration, rtol=1e-5, atol=2e-5)
    finally:
        f.remove_task(task.name)
        f.add_contact(contact)


def test_the_swing_path_starts_and_ends_at_rest_with_its_clearance() -> None:
    path = SwingTrajectory(np.array([0.0, -0.085, 0.0]), np.array([0.3, -0.12, -0.005]), 0.3, 0.05)
    p0, v0, a0 = path.at(0.0)
    p1, v1, a1 = path.at(0.3)
    np.testing.assert_allclose(p0, path.start)
    np.testing.assert_allclose(p1, path.end, atol=1e-12)
    for vector in (v0, a0, a1):
        np.testing.assert_allclose(vector, 0.0, atol=1e-9)
    np.testing.assert_allclose(v1[:2], 0.0, atol=1e-9)
    assert path.at(0.15)[0][2] == pytest.approx(0.05 + (path.start[2] + path.end[2]) / 2)
    assert path.at(0.4)[0][2] < path.end[2]  # a late landing keeps going down
    dt = 1e-6
    for t in (0.05, 0.12, 0.21):
        (pa, va, _), (pb, vb, _) = path.at(t - dt), path.at(t + dt)
        np.testing.assert_allclose((pb - pa) / (2 * dt), path.at(t)[1], atol=1e-7)
        np.testing.assert_allclose((vb - va) / (2 * dt), path.at(t)[2], atol=1e-5)


def test_an_early_horizontal_end_holds_the_landing_point_while_the_sole_comes_down() -> None:
    start, end = np.array([0.0, -0.085, 0.0]), np.array([0.1, -0.4, -0.005])
    path = SwingTrajectory(start, end, 0.2, 0.05, horizontal_fraction=0.8)
    for t in (0.16, 0.18, 0.2):
        p, v, a = path.at(t)
        np.testing.assert_allclose(p[:2], end[:2], atol=1e-12)  # over the landing point, at rest
        np.testing.assert_allclose(np.r_[v[:2], a[:2]], 0.0, atol=1e-9)
    assert path.at(0.16)[0][2] > path.at(0.18)[0][2] > path.at(0.2)[0][2]  # still coming down
    assert path.at(0.18)[1][2] < 0
    same = SwingTrajectory(start, end, 0.2, 0.05)  # the vertical profile does not depend on it
    for t in (0.05, 0.1, 0.17):
        assert path.at(t)[0][2] == pytest.approx(same.at(t)[0][2])
        assert abs(path.at(t)[0][1] - end[1]) < abs(same.at(t)[0][1] - end[1])  # further along
    dt = 1e-6
    for t in (0.05, 0.12, 0.17):
        (pa, va, _), (pb, vb, _) = path.at(t - dt), path.at(t + dt)
        np.testing.assert_allclose((pb - pa) / (2 * dt), path.at(t)[1], atol=1e-7)
        np.testing.assert_allclose((vb - va) / (2 * dt), path.at(t)[2], atol=1e-4)
    with pytest.raises(InvalidConfigError, match="horizontal_fraction"):
        SwingTrajectory(start, end, 0.2, 0.05, horizontal_fraction=0.0)


def test_a_capture_point_over_the_stance_sole_stays() -> None:
    xi = np.array([0.05, 0.1])  # inside the left sole: the ZMP can sit under it
    np.testing.assert_allclose(predicted_capture_point(xi, LEFT, 3.3, 0.3), xi)


def test_a_forward_capture_point_steps_forward_with_the_lighter_foot() -> None:
    plan = plan_step((LEFT, RIGHT), np.array([0.15, 0.0]), 3.3, 0.3, LIMITS)
    assert plan.swing == "right" and plan.stance == "left"  # 440 N < 450 N
    assert 0.2 < plan.landing[0] <= LIMITS.max_forward_m + 1e-12
    assert plan.miss_m == 0.0  # within reach: the landing sole holds the predicted capture point


def test_a_tie_goes_to_the_foot_on_the_capture_points_side_before_the_lighter_one() -> None:
    """Both feet hold a forward capture point (miss 0): one a little to the left of the feet's
    midpoint steps with the left foot though it carries more; one between them, the lighter."""
    for xi_y, swing in ((0.01, "left"), (-0.01, "right"), (0.0, "right")):
        plan = plan_step((LEFT, RIGHT), np.array([0.15, xi_y]), 3.3, 0.3, LIMITS)
        assert plan.miss_m == 0.0 and plan.swing == swing, xi_y
    heavier_right = Foot("right", RIGHT.center, 0.0, 0.20, 0.13, -1.0, 460.0)
    assert plan_step((LEFT, heavier_right), np.array([0.15, 0.0]), 3.3, 0.3, LIMITS).swing == "left"


@pytest.mark.parametrize(("xi_y", "swing"), [(0.2, "left"), (-0.2, "right")])
def test_a_sideways_capture_point_steps_with_the_foot_on_its_side(xi_y: float, swing: str) -> None:
    assert plan_step((LEFT, RIGHT), np.array([0.0, xi_y]), 3.3, 0.3, LIMITS).swing == swing


def test_a_turned_stance_sole_plans_in_the_robots_heading() -> None:
    """A push has turned the left (stance) sole by 60 deg: planned in its own heading, a step of
    the right foot toward a capture point far to the right lands ahead of the robot (the turned
    sole's right is the world's +x, -y); in the robot's heading (0) it lands to the right, level
    with the stance sole, heading as the robot does, and holds the capture point better."""
    turned = Foot("left", np.array([0.0, 0.085]), np.radians(60.0), 0.20, 0.13, 1.0, 900.0)
    right = Foot("right", np.array([0.0, -0.085]), 0.0, 0.20, 0.13, -1.0, 0.0)
    xi = np.array([0.0, -0.35])
    own = plan_step((turned, right), xi, 3.3, 0.2, LIMITS, only="right")
    robot = plan_step((turned, right), xi, 3.3, 0.2, LIMITS, only="right", heading_rad=0.0)
    assert own.yaw_rad == pytest.approx(np.radians(60.0)) and robot.yaw_rad == 0.0
    offset_own, offset_robot = own.landing - turned.center, robot.landing - turned.center
    assert offset_own[0] > 0.1  # ahead: the turned frame's lateral axis
    assert abs(offset_robot[0]) < 0.02 and -LIMITS.max_width_m - 1e-12 <= offset_robot[1] <= -LIMITS.min_width_m
    assert robot.miss_m < own.miss_m


def test_the_legs_never_cross() -> None:
    """Whatever the capture point, the swing sole lands on its own side of the stance sole,
    at least min_width_m from it and within reach."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        xi = rng.uniform(-1.5, 1.5, 2)
        for only in (None, "left", "right"):
            plan = plan_step((LEFT, RIGHT), xi, 3.3, 0.3, LIMITS, only=only, overshoot_m=0.06)
            stance = LEFT if plan.stance == "left" else RIGHT
            side = 1.0 if plan.swing == "left" else -1.0
            offset = plan.landing - stance.center
            assert LIMITS.min_width_m - 1e-12 <= side * offset[1] <= LIMITS.max_width_m + 1e-12
            assert -LIMITS.max_backward_m - 1e-12 <= offset[0] <= LIMITS.max_forward_m + 1e-12


def test_a_step_saves_a_push_that_floors_the_standing_robot() -> None:
    """1.3x the forward threshold floors Talos standing; with the step engaged at the onset it
    stands again after the step, both soles loaded, its CoM over the new support polygon."""
    from controller.step_fallback import StepFallback
    from models.support_polygon import SupportPolygon
    from safety_monitor.data.calibration import threshold_n
    from safety_monitor.data.simulate import make_push, simulate_push
    from safety_monitor.scenarios.parallel import OnsetTrigger

    push = make_push(TALOS, "abrupt", 1.3 * threshold_n("talos", "abrupt", 0.0), 1.5, 0.0)
    fallen, _ = simulate_push(TALOS, push)
    assert fallen.fell
    step = StepFallback(TALOS)
    # Its soles' rows are the contact wrench cone's (the standing controller's are not).
    assert all(c.contact_wrench_cone for c in step.controller.formulation.contacts)
    result, loop = simulate_push(TALOS, push, plugins=(OnsetTrigger(push.start_s),), fallback=step)
    assert not result.fell and loop.fallback_engaged_time_s is not None
    assert len(step.touchdowns_s) >= 1 and step.failures == 0
    state = loop.reader.read(loop.data)
    assert (state.sole_wrenches[:, 2] > 0.2 * 9.81 * 90.27 / 2).all()  # both soles carry load
    model, data = step.controller.model, step.controller.model.createData()
    pin.framesForwardKinematics(model, data, state.q)
    corners, moved = [], []
    for sole in TALOS.soles:
        placement = data.oMf[model.getFrameId(sole.frame)]
        for x, y in sole.corners_local():
            corners.append((placement.rotation @ np.array([x, y, 0.0]) + placement.translation)[:2])
        moved.append(placement.translation[:2].copy())
    polygon = SupportPolygon.from_points(np.array(corners))
    com = pin.centerOfMass(model, data, state.q)
    assert polygon.signed_distance(com[:2]) > 0.02  # well inside
    pin.framesForwardKinematics(model, data, step.controller.q_ref)
    standing = [data.oMf[model.getFrameId(sole.frame)].translation[:2] for sole in TALOS.soles]
    assert max(float(np.linalg.norm(a - b)) for a, b in zip(moved, standing, strict=True)) > 0.1  # it stepped


def test_adding_and_removing_a_task_restores_the_problem(qp: StandingQP) -> None:
    f = qp.formulation
    q = qp.q_ref
    f.update(q, np.zeros(qp.nv))
    before = [a.copy() for a in (f.H, f.g, f.A, f.l, f.u)]
    n, m, revision = f.n, f.m, f.revision
    task = FrameTask(f.contacts[0].frame_id, 10.0, 100.0, 20.0, name="swing")
    f.add_task(task)
    assert (f.n, f.m) == (n + 6, m + 6) and f.revision == revision + 1
    with pytest.raises(Exception, match="already active"):
        f.add_task(task)
    assert f.remove_task("swing") is task
    f.update(q, np.zeros(qp.nv))
    for old, new in zip(before, (f.H, f.g, f.A, f.l, f.u), strict=True):
        np.testing.assert_array_equal(old, new)


@pytest.mark.parametrize("robot", ["talos", "g1"])
def test_the_threshold_a_fallback_asks_for_is_known_without_building_it(robot: str) -> None:
    from controller.fallbacks import FALLBACKS, asked_threshold, fallback_alarm_threshold, make_fallback
    from robots import load_spec
    from safety_monitor.pretrained import pretrained_dir
    from safety_monitor.runtime.predictor_files import load_predictor

    spec = load_spec(robot)
    model = load_predictor(pretrained_dir(robot))
    for name in FALLBACKS:
        fallback = make_fallback(name, spec)
        fpr, fixed = getattr(fallback, "alarm_fpr", None), getattr(fallback, "alarm_threshold", None)
        assert fallback_alarm_threshold(name, spec) == fixed
        assert fallback_alarm_threshold(name, spec, model) == asked_threshold(fpr, fixed, model)
    # Read off the shipped model's curve at the robot's rate.
    from controller.step_fallback import STEP_CONFIGS

    config = STEP_CONFIGS[robot]
    assert config.alarm_fpr is not None
    expected = model.threshold_at_fpr(config.alarm_fpr)
    assert expected is not None and fallback_alarm_threshold("step", spec, model) == expected


def test_a_base_tilted_past_the_limit_hands_over_to_the_crouch_for_good() -> None:
    """Engaged upright, the step commands its QP; the base tilted 50 deg (past the 45 deg limit),
    the crouch takes over and keeps the command even once the base is upright again; at 40 deg
    it does not; with no limit it never does."""
    from dataclasses import replace

    from controller.plugins import Alarm, Tick
    from controller.step_fallback import STEP_CONFIGS, Phase, StepFallback
    from models.state import RobotState

    def tick(step: StepFallback, time_s: float, tilt_deg: float) -> Tick:
        q = step.controller.q_ref.copy()
        half = np.radians(tilt_deg) / 2  # about the x-axis: quaternion (x, y, z, w) = (sin, 0, 0, cos)
        q[3:7] = [np.sin(half), 0.0, 0.0, np.cos(half)]
        v = np.zeros(step.controller.nv)
        wrenches = np.zeros((2, 6))
        wrenches[:, 2] = 9.81 * 90.27 / 2
        state = RobotState(time_s, q, v, wrenches, np.zeros(step.controller.nj))
        return Tick(time_s, q, v, np.zeros(step.controller.nj), lambda: state)

    alarm = Alarm(1.0, "test", "critical fault", {})
    for limit, tilts, crouched in (
        (45.0, (0.0, 40.0, 50.0, 0.0), [False, False, True, True]),
        (None, (50.0,), [False]),
    ):
        step = StepFallback(TALOS, replace(STEP_CONFIGS["talos"], crouch_tilt_deg=limit))
        step.engage(tick(step, 1.0, 0.0), alarm)
        for k, (tilt, expected) in enumerate(zip(tilts, crouched, strict=True)):
            t = tick(step, 1.002 + 0.002 * k, tilt)
            command = step.command(t)
            assert (step.phase is Phase.CROUCH) is expected
            assert np.isfinite(command).all()
            if expected:
                assert step._crouch is not None
                np.testing.assert_array_equal(command, step._crouch.command(t))  # the crouch's torques
        assert (step.crouched_s is not None) is any(crouched)
        assert (step._crouch is None) is (limit is None)  # nothing built that cannot engage


def test_a_sole_left_unloaded_after_a_step_steps_under_the_robot() -> None:
    """Standing again after a step, the robot can end up on one foot while the QP still counts
    both soles (seen on G1 after a 0.43 m step: the trailing sole on its toe, unloaded for 0.5 s,
    the capture point inside the two soles' box until the fall). A sole unloaded for settle_s
    then steps; a loaded one, a short unloading, or standing before any step does not."""
    from controller.plugins import Alarm, Tick
    from controller.step_fallback import Phase, StepFallback
    from models.state import RobotState

    weight = 9.81 * 90.27

    def tick(step: StepFallback, time_s: float, left_n: float, right_n: float) -> Tick:
        q, v = step.controller.q_ref.copy(), np.zeros(step.controller.nv)
        wrenches = np.zeros((2, 6))
        wrenches[:, 2] = (left_n, right_n)  # spec.soles' order: left, right
        state = RobotState(time_s, q, v, wrenches, np.zeros(step.controller.nj))
        return Tick(time_s, q, v, np.zeros(step.controller.nj), lambda: state)

    def standing_after(steps: int) -> StepFallback:
        step = StepFallback(TALOS)
        step.engage(tick(step, 1.0, weight / 2, weight / 2), Alarm(1.0, "test", "critical fault", {}))
        step.phase = Phase.STANDING
        step.steps = [plan_step((LEFT, RIGHT), np.array([0.15, 0.0]), 3.3, 0.2, LIMITS)] * steps
        return step

    settle = standing_after(1).config.settle_s
    times = 1.002 + 0.002 * np.arange(round(settle / 0.002) + 2)
    for steps, left_n, expected in ((1, 0.0, "left_sole_link"), (1, weight / 2, None), (0, 0.0, None)):
        step = standing_after(steps)
        for t in times:
            step.command(tick(step, float(t), left_n, weight - left_n))
            if step.phase is Phase.SWING:
                break
        swung = step.steps[-1].swing if step.phase is Phase.SWING else None
        assert swung == expected, (steps, left_n)
        if expected is not None:
            assert t >= 1.002 + settle - 1e-9  # not before settle_s unloaded
    # Unloaded for less than settle_s, loaded again: the clock starts over.
    step = standing_after(1)
    for k, t in enumerate(times):
        left_n = weight / 2 if k == len(times) // 2 else 0.0
        step.command(tick(step, float(t), left_n, weight - left_n))
    assert step.phase is Phase.STANDING


def test_the_tie_break_reads_the_side_in_the_soles_heading_across_plus_minus_pi() -> None:
    """Both soles turned to face -x (yaws +-179 deg): the robot's left is the world's -y. A
    capture point ahead of the robot (world -x) and a little to the world's -y is on its left."""
    left = Foot("left", np.array([0.0, -0.085]), np.radians(179.0), 0.20, 0.13, 1.0, 450.0)
    right = Foot("right", np.array([0.0, 0.085]), np.radians(-179.0), 0.20, 0.13, -1.0, 440.0)
    plan = plan_step((left, right), np.array([-0.15, -0.01]), 3.3, 0.3, LIMITS)
    assert plan.miss_m == 0.0 and plan.swing == "left"  # the heavier foot, on the capture point's side


def test_the_capture_test_reads_the_soles_hull_not_its_bounding_box() -> None:
    """Staggered soles (the left one 0.3 m back and 0.1 m out): a capture point in the box's
    empty back-right corner, off both soles, is outside the support for the hull test (the
    default) and inside for the box test; one between the soles is inside for both. Seen on G1:
    the box test let a robot stand on with its capture point 1 cm off the hull, falling slowly,
    for 0.75 s."""
    from dataclasses import replace

    from controller.step_fallback import STEP_CONFIGS, StepFallback

    hull = StepFallback(TALOS)
    box = StepFallback(TALOS, replace(STEP_CONFIGS["talos"], capture_polygon=False))
    assert hull.config.capture_polygon
    for step in (hull, box):
        qp = step.controller
        qp.reset(step._q_ref)  # the soles' placements of the standing pose
        placement = qp.data.oMf[qp.formulation.contact("left_sole_link").frame_id]
        placement.translation = placement.translation + np.array([-0.3, 0.1, 0.0])
        qp._support_from_placements()
    (lo_x, lo_y), (hi_x, hi_y) = hull.controller.com_task.support_box
    back_right = np.array([lo_x + 0.02, lo_y + 0.02])
    middle = np.array([0.5 * (lo_x + hi_x), 0.5 * (lo_y + hi_y)])
    assert not hull._inside_support(back_right) and box._inside_support(back_right)
    assert hull._inside_support(middle) and box._inside_support(middle)


def test_a_capture_point_outside_after_touchdown_steps_at_once_with_prompt_step() -> None:
    """After a touchdown the robot settles ``settle_s`` before judging the next step; with
    ``prompt_step_s`` a capture point outside the support polygon starts the other foot's step
    once that much has passed, and one inside still waits. Without it, the settle is kept."""
    from dataclasses import replace

    from controller.plugins import Alarm, Tick
    from controller.step_fallback import STEP_CONFIGS, Phase, StepFallback
    from models.state import RobotState

    weight = 9.81 * 90.27

    def tick(step: StepFallback, time_s: float, lateral_mps: float) -> Tick:
        q, v = step.controller.q_ref.copy(), np.zeros(step.controller.nv)
        v[1] = lateral_mps  # the base (and nearly all the CoM) moving to the left
        wrenches = np.zeros((2, 6))
        wrenches[:, 2] = weight / 2
        state = RobotState(time_s, q, v, wrenches, np.zeros(step.controller.nj))
        return Tick(time_s, q, v, np.zeros(step.controller.nj), lambda: state)

    def first_swing_s(prompt_s: float | None, lateral_mps: float) -> float | None:
        step = StepFallback(TALOS, replace(STEP_CONFIGS["talos"], prompt_step_s=prompt_s))
        step.engage(tick(step, 1.0, 0.0), Alarm(1.0, "test", "critical fault", {}))
        step.phase, step._phase_s = Phase.LANDED, 1.0  # the right foot has just landed
        plan = plan_step((LEFT, RIGHT), np.array([0.0, -0.3]), 3.3, 0.2, LIMITS)
        assert plan.swing == "right"
        step.steps = [replace(plan, swing="right_sole_link", stance="left_sole_link")]
        for t in 1.002 + 0.002 * np.arange(round(step.config.settle_s / 0.002) + 2):
            step.command(tick(step, float(t), lateral_mps))
            if step.phase is Phase.SWING:
                assert step.steps[-1].swing == "left_sole_link"  # the other foot
                return float(t) - 1.0
        return None

    settle = STEP_CONFIGS["talos"].settle_s
    outside = 1.0  # m/s: the capture point about 0.3 m to the left, off both soles
    assert first_swing_s(0.03, outside) == pytest.approx(0.03, abs=0.0021)
    assert first_swing_s(None, outside) == pytest.approx(settle, abs=0.0021)
    assert first_swing_s(0.03, 0.0) is None  # inside: it settles and stands
    with pytest.raises(InvalidConfigError, match="prompt_step_s"):
        replace(STEP_CONFIGS["talos"], prompt_step_s=settle + 0.01)


def _step_tick(step: object, time_s: float, q: np.ndarray, v: np.ndarray, loads: tuple[float, float]) -> object:
    """A tick of ``step``'s robot at (q, v) whose soles (left, right) carry ``loads`` [N]."""
    from controller.plugins import Tick
    from models.state import RobotState

    nj = step.controller.nj  # type: ignore[attr-defined]
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = loads
    state = RobotState(time_s, q, v, wrenches, np.zeros(nj))
    return Tick(time_s, q, v, np.zeros(nj), lambda: state)


def _left_sole_lifted(step: object) -> np.ndarray:
    """The standing posture with the left knee bent: its sole 9 cm off the floor."""
    model = step.controller.model  # type: ignore[attr-defined]
    q = step.controller.q_ref.copy()  # type: ignore[attr-defined]
    for joint, delta in (("leg_left_4_joint", 0.5), ("leg_left_3_joint", -0.25), ("leg_left_5_joint", -0.25)):
        q[model.joints[model.getJointId(joint)].idx_q] += delta
    return q


def test_a_sole_lifted_on_engagement_steps_at_once_and_aims_at_the_floor() -> None:
    """Engaged with the left sole 9 cm up and unloaded (the loop's QP had released it), the step
    made it a contact again (the QP asked it for 417 N while it measured 0) and, once it stepped,
    aimed its swing at the soles' mean height, 4 cm over the floor; at the grace's end it became
    a contact in the air. Now it steps at once, aims just under the floor, and is no contact
    while it hangs in the air."""
    from controller.plugins import Alarm
    from controller.step_fallback import GRACE_CLEARANCE_M, Phase, StepFallback

    step = StepFallback(TALOS)
    weight = step._weight_n
    q = _left_sole_lifted(step)
    v = np.zeros(step.controller.nv)
    v[1] = 1.0  # the capture point moving left
    floor = step.controller.lowest_corner_z("right_sole_link", q)
    assert step.controller.sole_clearance_m("left_sole_link", q) > 0.08
    step.engage(_step_tick(step, 1.0, q, v, (0.0, weight)), Alarm(1.0, "test", "critical fault", {}))
    assert step.phase is Phase.SWING and step.steps[-1].swing == "left_sole_link"
    assert [c.name for c in step.controller.formulation.contacts] == ["right_sole_link"]
    _, trajectory, _ = step._swing
    assert -0.01 < float(trajectory.end[2]) - floor < 0.0  # under the floor, by its 5 mm
    c = step.config
    t = 1.0
    while t < 1.0 + c.swing_s + 2 * c.touchdown_grace_s - 0.004:  # the sole never comes down
        t += 0.002
        step.command(_step_tick(step, t, q, v, (0.0, weight)))
        assert step.phase is Phase.SWING, t
    for _ in range(4):
        t += 0.002
        step.command(_step_tick(step, t, q, v, (0.0, weight)))
    assert step.phase is Phase.LANDED  # two graces at most
    assert step.controller.sole_clearance_m("left_sole_link", q) > GRACE_CLEARANCE_M


def test_the_step_after_a_touchdown_in_the_air_aims_at_the_floor() -> None:
    """A touchdown made at the grace's end with the sole still 9 cm up set the CoM task's ground
    (the soles' mean height) with that sole in it; the next step, once both soles stood flat,
    aimed its swing at that stale height, 4 cm over the floor. The ground is read at lift-off."""
    from controller.plugins import Alarm
    from controller.step_fallback import Phase, StepFallback

    step = StepFallback(TALOS)
    weight = step._weight_n
    up, flat = _left_sole_lifted(step), step.controller.q_ref.copy()
    floor = step.controller.lowest_corner_z("right_sole_link", flat)
    v = np.zeros(step.controller.nv)
    v[1] = 1.0
    step.engage(_step_tick(step, 1.0, up, v, (0.0, weight)), Alarm(1.0, "test", "critical fault", {}))
    t = 1.0
    while step.phase is Phase.SWING:  # the left sole stays up: a touchdown after two graces
        t += 0.002
        step.command(_step_tick(step, t, up, v, (0.0, weight)))
    assert step.controller.com_task.ground_z_m > floor + 0.03  # the sole in the air counted
    v[1] = -1.0  # both soles down and loaded, the capture point out to the right: the right foot steps
    while step.phase is Phase.LANDED:
        t += 0.002
        step.command(_step_tick(step, t, flat, v, (weight / 2, weight / 2)))
    assert step.phase is Phase.SWING and step.steps[-1].swing == "right_sole_link"
    _, trajectory, _ = step._swing
    assert -0.01 < float(trajectory.end[2]) - floor < 0.0  # under the floor, by its 5 mm


def test_the_step_after_a_touchdown_on_the_floor_keeps_its_ground() -> None:
    """After a touchdown by load the next swing aims at the soles' mean height of that touchdown,
    not at the mean at its own lift-off (read at every lift-off, the aim moved by the few mm a
    tilted sole's frame rises, and G1's count-60 study saved 50 of 58 against 53)."""
    from controller.plugins import Alarm
    from controller.step_fallback import Phase, StepFallback

    step = StepFallback(TALOS)
    weight = step._weight_n
    flat = step.controller.q_ref.copy()
    v = np.zeros(step.controller.nv)
    v[1] = 1.0
    step.engage(_step_tick(step, 1.0, flat, v, (weight / 2, weight / 2)), Alarm(1.0, "test", "critical fault", {}))
    t = 1.002
    step.command(_step_tick(step, t, flat, v, (weight / 2, weight / 2)))
    assert step.phase is Phase.SWING and step.steps[-1].swing == "left_sole_link"
    while step.phase is Phase.SWING:  # the left sole loaded from 60 % of the swing on: a touchdown by load
        t += 0.002
        landed = t - 1.002 > 0.6 * step.config.swing_s
        step.command(_step_tick(step, t, flat, v, (weight / 2 if landed else 0.0, weight)))
    ground = step.controller.com_task.ground_z_m
    raised = flat.copy()
    raised[2] += 0.003  # both soles' frames 3 mm up at the next lift-off
    v[1] = -1.0
    while step.phase is Phase.LANDED:
        t += 0.002
        step.command(_step_tick(step, t, raised, v, (weight / 2, weight / 2)))
    assert step.phase is Phase.SWING and step.steps[-1].swing == "right_sole_link"
    _, trajectory, _ = step._swing
    assert float(trajectory.end[2]) == pytest.approx(ground - 0.005, abs=1e-9)


def test_an_unknown_sole_force_changes_no_phase() -> None:
    """A NaN left sole force read as unloaded: standing after a step, the robot stepped under it
    after settle_s; held, it stands, counted."""
    from controller.plugins import Alarm
    from controller.step_fallback import Phase, StepFallback

    step = StepFallback(TALOS)
    weight = step._weight_n
    q, v = step.controller.q_ref.copy(), np.zeros(step.controller.nv)
    step.engage(_step_tick(step, 1.0, q, v, (weight / 2, weight / 2)), Alarm(1.0, "test", "critical fault", {}))
    step.phase = Phase.STANDING
    step.steps = [plan_step((LEFT, RIGHT), np.array([0.15, 0.0]), 3.3, 0.2, LIMITS)]
    for k in range(1, 121):
        step.command(_step_tick(step, 1.0 + 0.002 * k, q, v, (float("nan"), weight)))
    assert step.phase is Phase.STANDING and step.unknown_load_ticks == 120


def test_a_failed_load_cell_neither_freezes_a_swing_nor_stops_a_step() -> None:
    """A NaN sole force skipped the whole phase update: a swing under way stayed in SWING for good,
    its reference frozen in the air (one load cell failed for 2 s), and a capture point 0.45 m
    out never stepped. Now only the decisions that read the loads wait: the swing touches down
    by its height, and the capture point steps."""
    from controller.plugins import Alarm
    from controller.step_fallback import Phase, StepFallback

    step = StepFallback(TALOS)
    weight = step._weight_n
    q, v = step.controller.q_ref.copy(), np.zeros(step.controller.nv)
    v[1] = 1.0  # the capture point runs left: a step at once
    step.engage(_step_tick(step, 1.0, q, v, (weight / 2, weight / 2)), Alarm(1.0, "test", "critical fault", {}))
    t = 1.002
    step.command(_step_tick(step, t, q, v, (weight / 2, weight / 2)))
    assert step.phase is Phase.SWING
    swing = step._order.index(step.steps[-1].swing)
    task = step._swing_tasks[step.steps[-1].swing]
    references = []
    for _ in range(300):
        t += 0.002
        loads = [weight, weight]
        loads[swing] = float("nan")
        step.command(_step_tick(step, t, q, v, (loads[0], loads[1])))
        if step.phase is Phase.SWING:
            references.append(task.position_ref.copy())
    assert step.phase is not Phase.SWING and step.touchdowns_s and step.unknown_load_ticks == 300
    assert len(references) > 10 and np.linalg.norm(references[-1] - references[0]) > 0.01  # it moved on
    waiting = StepFallback(TALOS)
    still = np.zeros(waiting.controller.nv)
    waiting.engage(
        _step_tick(waiting, 1.0, q, still, (weight / 2, weight / 2)), Alarm(1.0, "test", "critical fault", {})
    )
    moving = still.copy()
    moving[1] = 1.5
    for k in range(50):
        waiting.command(_step_tick(waiting, 1.002 + 0.002 * k, q, moving, (float("nan"), weight)))
    assert len(waiting.steps) == 1 and waiting.phase is Phase.SWING


def test_a_landing_waits_out_a_tick_of_unknown_loads() -> None:
    """Settled after a touchdown, the trailing sole unloaded: it steps. A NaN load on the settle
    tick read the trailing sole as loaded and stood the robot (the unloaded sole caught settle_s
    later, 77 ticks); now that decision waits for known loads and is the same one tick later."""
    from controller.plugins import Alarm
    from controller.step_fallback import Phase, StepFallback

    seconds = []
    for unknown_first in (False, True):
        step = StepFallback(TALOS)
        weight = step._weight_n
        q, v = step.controller.q_ref.copy(), np.zeros(step.controller.nv)
        step.engage(_step_tick(step, 1.0, q, v, (weight / 2, weight / 2)), Alarm(1.0, "test", "critical fault", {}))
        plan = plan_step((LEFT, RIGHT), np.array([0.0, -0.15]), 3.3, 0.2, LIMITS)
        step.steps, step.phase, step._phase_s = [plan], Phase.LANDED, 1.0
        trailing = step._order.index(next(n for n in step._order if n != plan.swing))
        loads = [weight, weight]
        loads[trailing] = 0.0
        t = 1.0 + step.config.settle_s + 0.001
        if unknown_first:
            unknown = list(loads)
            unknown[trailing] = float("nan")
            step.command(_step_tick(step, t, q, v, (unknown[0], unknown[1])))
            assert step.phase is Phase.LANDED and len(step.steps) == 1
            t += 0.002
        step.command(_step_tick(step, t, q, v, (loads[0], loads[1])))
        assert len(step.steps) == 2, unknown_first
        seconds.append(t)
    assert seconds[1] == pytest.approx(seconds[0] + 0.002)


def test_a_replanned_step_records_the_orientation_its_sole_is_commanded_to() -> None:
    """The replans followed the base's heading in the plan while the swing task kept the
    lift-off yaw: ``steps[-1]`` described a landing the controller was not commanding."""
    from controller.plugins import Alarm
    from controller.step_fallback import Phase, StepFallback

    step = StepFallback(TALOS)
    weight = step._weight_n
    q, v = step.controller.q_ref.copy(), np.zeros(step.controller.nv)
    v[0] = 1.0
    step.engage(_step_tick(step, 1.0, q, v, (weight / 2, weight / 2)), Alarm(1.0, "test", "critical fault", {}))
    t = 1.0
    while step.phase is not Phase.SWING:
        t += 0.002
        step.command(_step_tick(step, t, q, v, (weight / 2, weight / 2)))
    turned = q.copy()
    turned[3:7] = pin.Quaternion(pin.utils.rpyToMatrix(0.0, 0.0, 0.35)).coeffs()  # the base yawed 20 deg
    for _ in range(5):
        t += 0.002
        step.command(_step_tick(step, t, turned, v, (0.0, weight)))
    task = step._swing_tasks[step.steps[-1].swing]
    yaw = float(np.arctan2(task.rotation_ref[1, 0], task.rotation_ref[0, 0]))
    assert step.steps[-1].yaw_rad == pytest.approx(yaw, abs=1e-12)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"touchdown_fraction": 0.5}, "touchdown_fraction"),
        ({"touchdown_fraction": 0.6}, "touchdown_fraction"),
        ({"replan_fraction": 0.6, "swing_horizontal_fraction": 0.5}, "replan_fraction"),
    ],
)
def test_step_configs_that_defeat_their_purpose_are_refused(change: dict[str, float], field: str) -> None:
    """At touchdown_fraction 0.5 both soles of a balanced stance read unloaded (the robot stepped
    after every landing to max_steps); a replan after the sole's horizontal motion ended jumped
    its reference with no velocity."""
    from controller.step_fallback import StepConfig

    with pytest.raises(InvalidConfigError) as refused:
        StepConfig(**change)  # type: ignore[arg-type]
    assert refused.value.field == field


def test_step_limits_refuse_an_infinite_or_nan_reach_by_name() -> None:
    for field, value in (("max_width_m", float("inf")), ("max_forward_m", float("nan")), ("min_width_m", -0.1)):
        arguments = {"max_forward_m": 0.45, "max_backward_m": 0.35, "min_width_m": 0.17, "max_width_m": 0.50}
        with pytest.raises(InvalidConfigError) as refused:
            StepLimits(**{**arguments, field: value})
        assert refused.value.field == field


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"clearance_m": float("inf")}, "clearance_m"),  # a NaN and infinite reference
        ({"descent_mps": float("nan")}, "descent_mps"),
        ({"descent_mps": -1.0}, "descent_mps"),  # the reference rose after the swing
        ({"start": np.array([np.nan, 0.0, 0.0])}, "start"),
        ({"end": np.zeros(2)}, "end"),
        ({"duration_s": float("inf")}, "duration_s"),
        # A string or None raised a bare TypeError; True was a 1 s swing.
        ({"duration_s": "0.2"}, "duration_s"),
        ({"duration_s": None}, "duration_s"),
        ({"duration_s": True}, "duration_s"),
        ({"clearance_m": None}, "clearance_m"),
        ({"horizontal_fraction": "1"}, "horizontal_fraction"),
    ],
)
def test_a_swing_of_non_finite_or_wrong_sized_inputs_is_refused(change: dict[str, object], field: str) -> None:
    given: dict[str, object] = {"start": np.zeros(3), "end": np.array([0.2, 0.0, 0.0]), "duration_s": 0.2}
    given["clearance_m"] = 0.05
    with pytest.raises(InvalidConfigError) as error:
        SwingTrajectory(**(given | change))  # type: ignore[arg-type]
    assert error.value.field == field


def test_a_swing_of_minutes_is_refused() -> None:
    """StepConfig(swing_s=300) was taken, and the planner's exp(omega T) overflowed on every tick
    (the loop sent its safe command; the error named no field)."""
    from controller.step_fallback import StepConfig

    with pytest.raises(InvalidConfigError) as error:
        StepConfig(swing_s=300.0)
    assert error.value.field == "swing_s"


def test_a_real_tie_is_decided_by_the_side_and_a_rounded_miss() -> None:
    """Both feet's plans hold the capture point (miss 0 each, checked): the side decides, against
    the load; and misses equal to the millimetre are a tie too (0.0344 and 0.0341 m: the
    sub-millimetre difference chose the foot off the capture point's side)."""
    for xi_y, swing in ((0.005, "left"), (-0.005, "right")):
        xi = np.array([0.12, xi_y])
        misses = [plan_step((LEFT, RIGHT), xi, 3.3, 0.3, LIMITS, only=foot).miss_m for foot in ("left", "right")]
        assert misses == [0.0, 0.0]
        assert plan_step((LEFT, RIGHT), xi, 3.3, 0.3, LIMITS).swing == swing  # left is the heavier
    ahead = Foot("left", np.array([0.01, 0.085]), 0.0, 0.20, 0.13, 1.0, 450.0)
    xi = np.array([0.28, 0.0175])
    left, right = (plan_step((ahead, RIGHT), xi, 3.3, 0.3, LIMITS, only=foot).miss_m for foot in ("left", "right"))
    assert left > right and round(left, 3) == round(right, 3)
    assert plan_step((ahead, RIGHT), xi, 3.3, 0.3, LIMITS).swing == "left"


def test_the_landing_overshoots_by_its_distance_and_the_miss_reads_the_soles_length_along_x() -> None:
    """The overshoot is overshoot_m metres past the predicted capture point (not scaled by how far
    the capture point moves); a point 0.09 m ahead of a 0.20 x 0.13 m sole's centre is on it."""
    plan = plan_step((LEFT, RIGHT), np.array([0.1, -0.15]), 3.3, 0.2, LIMITS, overshoot_m=0.06)  # within reach
    assert plan.miss_m == 0.0 and float(np.linalg.norm(plan.landing - plan.capture_point_td)) == pytest.approx(0.06)
    assert _miss_m(np.array([0.09, 0.0]), np.zeros(2), 0.0, LEFT) == 0.0
    assert _miss_m(np.array([0.0, 0.09]), np.zeros(2), 0.0, LEFT) == pytest.approx(0.09 - 0.065)
    with pytest.raises(InvalidConfigError) as refused:  # no width to step to
        StepLimits(max_forward_m=0.45, max_backward_m=0.35, min_width_m=0.2, max_width_m=0.2)
    assert refused.value.field == "min_width_m"


def test_a_swing_shorter_than_a_few_control_ticks_is_refused() -> None:
    """swing_s 0.1 ms jumped the sole's reference the whole step on the first tick after lift-off,
    and touchdown (armed half a swing in) was taken on that tick, the sole still loaded."""
    from controller.step_fallback import MIN_SWING_S, STEP_CONFIGS, StepConfig

    with pytest.raises(InvalidConfigError) as error:
        StepConfig(swing_s=1e-4)
    assert error.value.field == "swing_s"
    assert StepConfig(swing_s=MIN_SWING_S).swing_s == MIN_SWING_S
    assert all(config.swing_s > MIN_SWING_S for config in STEP_CONFIGS.values())


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"overshoot_m": float("nan")}, "overshoot_m"),
        ({"overshoot_m": float("inf")}, "overshoot_m"),
        ({"overshoot_m": -1.0}, "overshoot_m"),  # the landing behind the capture point it chases
        ({"heading_rad": float("nan")}, "heading_rad"),
        ({"omega": 10**400}, "omega"),
    ],
)
def test_a_plan_of_a_non_finite_overshoot_or_heading_is_refused(change: dict[str, object], field: str) -> None:
    """The docstring said a NaN landing is refused; the overshoot and heading went unchecked."""
    arguments: dict[str, object] = {"omega": 3.3, "overshoot_m": 0.06, "heading_rad": 0.0}
    arguments.update(change)
    omega = arguments.pop("omega")
    with pytest.raises(InvalidConfigError) as refused:
        plan_step((LEFT, RIGHT), np.array([0.15, 0.0]), omega, 0.2, LIMITS, **arguments)  # type: ignore[arg-type]
    assert refused.value.field == field


def _corners(center: np.ndarray, yaw: float, length_m: float, width_m: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    half = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length_m / 2, width_m / 2]
    return center + half @ np.array([[c, s], [-s, c]])


def _gap_m(a: np.ndarray, b: np.ndarray) -> float:
    """The separating-axis gap of two rectangles given by their corners (negative: overlap)."""
    gaps = []
    for corners in (a, b):
        for k in range(2):
            edge = corners[k + 1] - corners[k]
            axis = np.array([-edge[1], edge[0]]) / np.linalg.norm(edge)
            pa, pb = a @ axis, b @ axis
            gaps.append(max(pb.min() - pa.max(), pa.min() - pb.max()))
    return float(max(gaps))


@pytest.mark.parametrize("turn_deg", [0.0, 15.0, 30.0, 45.0, 60.0, 90.0])
def test_an_inward_step_keeps_clear_of_a_stance_sole_turned_from_the_heading(
    turn_deg: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The lateral bound min_width_m clears a stance sole along the robot's heading; one turned
    30-70 deg (a push turns soles, 51 deg seen on Talos) was overlapped by the landing, and came
    within the clearance from 20 deg. Up to 15 deg, and for a landing ahead of the stance sole at
    any turn, the plan is the one it was."""
    import controller.step_plan as step_plan

    turned = Foot("right", RIGHT.center, -np.radians(turn_deg), 0.20, 0.13, -1.0, 440.0)
    stance = _corners(turned.center, turned.yaw_rad, 0.20, 0.13)

    def plans() -> tuple[step_plan.StepPlan, step_plan.StepPlan]:
        inward = step_plan.plan_for(LEFT, turned, np.array([0.0, -0.07]), 3.3, 0.2, LIMITS, 0.06, heading_rad=0.0)
        ahead = step_plan.plan_for(LEFT, turned, np.array([0.6, 0.0]), 3.3, 0.2, LIMITS, 0.06, heading_rad=0.0)
        return inward, ahead

    inward, ahead = plans()
    assert step_plan.FOOT_CLEARANCE_M == 0.01
    assert _gap_m(_corners(inward.landing, inward.yaw_rad, 0.20, 0.13), stance) >= 0.01 - 1e-9
    for x in np.linspace(-0.12, 0.12, 9):  # inward and a little ahead or behind: still clear
        plan = step_plan.plan_for(LEFT, turned, np.array([x, -0.07]), 3.3, 0.2, LIMITS, 0.06, heading_rad=0.0)
        assert _gap_m(_corners(plan.landing, plan.yaw_rad, 0.20, 0.13), stance) >= 0.01 - 1e-9, x
    monkeypatch.setattr(step_plan, "_clear_of_stance", lambda *_: 0.0)  # the plan before
    inward_before, ahead_before = plans()
    np.testing.assert_array_equal(ahead.landing, ahead_before.landing)  # clear by x alone
    if turn_deg <= 15:
        np.testing.assert_array_equal(inward.landing, inward_before.landing)
    elif turn_deg in (45, 60):  # the plan before overlapped it
        assert _gap_m(_corners(inward_before.landing, inward_before.yaw_rad, 0.20, 0.13), stance) < 0

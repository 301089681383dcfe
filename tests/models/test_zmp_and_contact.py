"""ZMP, contact point and support polygon from MuJoCo's contact forces on a standing robot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from controller.standing import settle
from models.state import RobotState
from models.whole_body import WholeBodyModel
from robots import TALOS, InvalidStateError, RobotSpec
from robots.pinocchio_model import standing_configuration


def test_zmp_matches_com_projection_when_standing_still(spec: RobotSpec) -> None:
    _, data, reader, body = settle(spec, duration_s=3.0)
    state = reader.read(data)
    balance = body.update(state)
    # The soles carry the weight, and the ZMP of a still robot is under its CoM.
    assert state.sole_wrenches[:, 2].sum() == pytest.approx(body.mass_kg * 9.81, rel=0.01)
    assert np.linalg.norm(balance.zmp[:2] - balance.com[:2]) < 0.005
    assert balance.sole_flat.all()
    np.testing.assert_allclose(balance.contact_point, balance.zmp)
    assert balance.zmp_margin_m > 0.02


def test_flat_double_stance_polygon_is_hull_of_both_soles(spec: RobotSpec) -> None:
    _, data, reader, body = settle(spec, duration_s=0.5)
    balance = body.update(reader.read(data))
    left, _right = spec.soles
    # Both soles are parallel to x in the nominal stance: the hull is one rectangle spanning both.
    separation = abs(balance.sole_positions[0, 1] - balance.sole_positions[1, 1])
    expected = left.length_m * (separation + left.width_m)
    assert balance.support_polygon.area_m2 == pytest.approx(expected, rel=0.01)
    # Every sole corner lies inside or on the polygon's edge.
    for k, sole in enumerate(spec.soles):
        for x, y in sole.corners_local():
            corner = balance.sole_positions[k, :2] + np.array([x, y])
            assert balance.support_polygon.signed_distance(corner) > -1e-3


def _state(body: WholeBodyModel, q: np.ndarray, wrenches: np.ndarray) -> RobotState:
    return RobotState(0.0, q, np.zeros(body.nv), wrenches, np.zeros(body.nv - 6))


def test_contact_point_moves_to_the_rotation_edge_when_the_feet_tilt() -> None:
    body = WholeBodyModel(TALOS)
    q = standing_configuration(TALOS, body.model)
    weight = np.array([0, 0, 400.0, 0, 0, 0])
    flat = body.update(_state(body, q, np.stack([weight, weight])))
    assert flat.sole_flat.all()
    # Pitch the whole robot forward about the toe line: the heels lift, the toes stay down.
    toe_x = flat.sole_positions[0, 0] + TALOS.soles[0].length_m / 2
    tilt = pin.SE3(pin.exp3(np.array([0, 0.1, 0])), np.zeros(3))
    pivot = pin.SE3(np.eye(3), np.array([toe_x, 0, 0]))
    base = pin.XYZQUATToSE3(q[:7])
    q_tilted = q.copy()
    q_tilted[:7] = pin.SE3ToXYZQUAT(pivot * tilt * pivot.inverse() * base)
    # Toe loaded: CoP at the front of each sole (ty = -fz * x_cop), the ZMP near the toes too.
    toe_load = np.array([0, 0, 400.0, 0, -400.0 * TALOS.soles[0].length_m / 2, 0])
    tilted = body.update(_state(body, q_tilted, np.stack([toe_load, toe_load])))
    assert not tilted.sole_flat.any()
    assert tilted.contact_point[0] == pytest.approx(toe_x, abs=1e-6)
    # The rule reads the tilt, not the CoP: with the wrenches' CoPs mid-sole (the ZMP about 0.1 m
    # behind the toes) the tilted soles still pivot on their toe edge.
    mid_load = np.array([0, 0, 400.0, 0, 0, 0])
    tilted = body.update(_state(body, q_tilted, np.stack([mid_load, mid_load])))
    assert not tilted.sole_flat.any()
    assert tilted.contact_point[0] == pytest.approx(toe_x, abs=1e-6)
    assert toe_x - tilted.zmp[0] > 0.05
    # Only the toe edges support: a thin polygon.
    assert tilted.support_polygon.area_m2 < 1e-3


def test_unloaded_robot_is_not_in_contact() -> None:
    body = WholeBodyModel(TALOS)
    q = standing_configuration(TALOS, body.model)
    balance = body.update(_state(body, q, np.zeros((2, 6))))
    assert not balance.in_contact
    np.testing.assert_allclose(balance.zmp[:2], balance.com[:2])


@pytest.mark.parametrize(
    ("field", "change"),
    [
        ("q", lambda s, n: dataclasses.replace(s, q=s.q[:-1])),
        ("q", lambda s, n: dataclasses.replace(s, q=np.where(np.arange(n) == 9, np.nan, s.q))),
        ("v", lambda s, n: dataclasses.replace(s, v=np.zeros(3))),
        ("sole_wrenches", lambda s, n: dataclasses.replace(s, sole_wrenches=np.full((2, 6), np.inf))),
        ("tau", lambda s, n: dataclasses.replace(s, tau=np.zeros(5))),
        ("time_s", lambda s, n: dataclasses.replace(s, time_s=float("nan"))),
        ("time_s", lambda s, n: dataclasses.replace(s, time_s=None)),
        ("time_s", lambda s, n: dataclasses.replace(s, time_s="0.1")),
        ("q", lambda s, n: dataclasses.replace(s, q=s.q.tolist())),  # Pinocchio refused it, unnamed
        ("q", lambda s, n: dataclasses.replace(s, q=s.q.astype(complex))),
        ("q", lambda s, n: dataclasses.replace(s, q=s.q.astype(str))),  # a bare TypeError from the quaternion's norm
        ("q", lambda s, n: dataclasses.replace(s, q=s.q.astype(np.float16))),  # passed; Pinocchio refused it, unnamed
        ("v", lambda s, n: dataclasses.replace(s, v=s.v.astype(np.longdouble))),
    ],
)
def test_bad_state_names_the_field(field: str, change) -> None:  # type: ignore[no-untyped-def]
    body = WholeBodyModel(TALOS)
    q = standing_configuration(TALOS, body.model)
    good = _state(body, q, np.zeros((2, 6)))
    with pytest.raises(InvalidStateError) as err:
        body.update(change(good, body.nq))
    assert err.value.field == field


def test_sole_wrench_fast_path_equals_the_contact_sum(spec: RobotSpec) -> None:
    _, data, reader, _ = settle(spec, duration_s=1.0)
    assert reader._sole_owns_body  # our scenes: the sole box is the foot's only colliding geom
    np.testing.assert_allclose(reader.sole_wrenches(data), reader.sole_wrenches_from_contacts(data), atol=1e-9)


def test_sole_normal_forces_are_the_wrenches_normal_column(spec: RobotSpec) -> None:
    """The loads read alone (the sole release's every tick) are the wrenches' fz, a foot pushed or not."""
    import mujoco

    scene, data, reader, _ = settle(spec, duration_s=0.5)
    data.xfrc_applied[scene.base_body_id, :3] = [0.0, 120.0, 0.0]  # rock it toward one sole
    for _ in range(100):
        mujoco.mj_step(scene.model, data)
    loads = reader.sole_normal_forces(data)
    assert loads.shape == (2,) and abs(loads[0] - loads[1]) > 5  # a sideways push: the soles loaded unequally
    np.testing.assert_allclose(loads, reader.sole_wrenches(data)[:, 2], rtol=1e-12, atol=1e-9)
    data.xfrc_applied[reader._sole_bodies[1], :3] = [50.0, 0.0, 0.0]  # the summed-contacts path
    mujoco.mj_step(scene.model, data)
    np.testing.assert_allclose(reader.sole_normal_forces(data), reader.sole_wrenches(data)[:, 2], atol=1e-9)


def test_sole_normal_forces_read_the_data_they_are_given(spec: RobotSpec) -> None:
    """The loads keep views of the MjData they last read: another MjData of the same scene (a
    second loop on one reader) must be read, not the first one's memory."""
    import mujoco

    scene, data, reader, _ = settle(spec, duration_s=0.5)
    other = mujoco.MjData(scene.model)
    other.qpos[:] = data.qpos
    other.qvel[:] = data.qvel
    other.xfrc_applied[scene.base_body_id, :3] = [0.0, -150.0, 0.0]  # rocked the other way
    for _ in range(100):
        mujoco.mj_step(scene.model, other)
    first = reader.sole_normal_forces(data)
    second = reader.sole_normal_forces(other)
    assert abs(second[0] - first[0]) > 5
    np.testing.assert_allclose(second, reader.sole_wrenches(other)[:, 2], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(reader.sole_normal_forces(data), first, rtol=0, atol=0)


def test_a_copied_reader_reads_its_copied_data(spec: RobotSpec) -> None:
    """A reader copied (or pickled) with its MjData after a read: the copy's kept views would be
    copies of their own, bound to nothing, and it read the old loads while the copied MjData
    moved on."""
    import copy
    import pickle

    import mujoco

    scene, data, reader, _ = settle(spec, duration_s=0.5)
    reader.sole_normal_forces(data)  # views of data kept
    for duplicate in (lambda x: copy.deepcopy(x), lambda x: pickle.loads(pickle.dumps(x))):
        reader_copy, data_copy = duplicate((reader, data))
        data_copy.xfrc_applied[scene.base_body_id, :3] = [0.0, 150.0, 0.0]
        for _ in range(100):
            mujoco.mj_step(scene.model, data_copy)
        np.testing.assert_allclose(
            reader_copy.sole_normal_forces(data_copy), reader_copy.sole_wrenches(data_copy)[:, 2], rtol=1e-12, atol=1e-9
        )


def test_a_push_on_a_foot_is_no_contact_force(spec: RobotSpec) -> None:
    """MuJoCo's cfrc_ext holds the force applied to a body besides its contacts: read as it was,
    a 50 N push on a foot (or the viewer's drag) came out as 50 N of sole wrench."""
    import mujoco

    scene, data, reader, _ = settle(spec, duration_s=0.5)
    foot = reader._sole_bodies[0]
    data.xfrc_applied[foot, :3] = [50.0, 0.0, 0.0]
    mujoco.mj_step(scene.model, data)
    np.testing.assert_allclose(reader.sole_wrenches(data), reader.sole_wrenches_from_contacts(data), atol=1e-9)


def test_a_reader_refuses_another_robots_data_and_bad_configurations() -> None:
    from robots import G1
    from robots.scene import build_scene

    talos, g1 = build_scene(TALOS), build_scene(G1)
    from models.mujoco_adapter import MujocoStateReader

    for reader, data in ((MujocoStateReader(g1), talos.make_data()), (MujocoStateReader(talos), g1.make_data())):
        with pytest.raises(InvalidStateError) as refused:
            reader.read(data)
        assert refused.value.field == "data"
    reader, data = MujocoStateReader(talos), talos.make_data()
    q = standing_configuration(TALOS)
    for name, bad_q, bad_v in (("q", q[:-1], None), ("q", np.where(np.arange(len(q)) == 9, np.nan, q), None)):
        with pytest.raises(InvalidStateError) as refused:
            reader.write_configuration(data, bad_q, bad_v)
        assert refused.value.field == name
    with pytest.raises(InvalidStateError) as refused:
        reader.write_configuration(data, q, np.zeros(3))
    assert refused.value.field == "v"


def test_a_net_pull_on_the_soles_puts_the_zmp_under_the_com_not_at_a_division_by_it() -> None:
    """One sole loaded (50 N), the other pulling (-200 N, within the gate's bounds: G1's soles
    read down to -2 m g): the net normal force is negative, so no ZMP exists; it is the CoM's
    projection, never the wrenches divided by a negative or zero force."""
    body = WholeBodyModel(TALOS)
    q = standing_configuration(TALOS, body.model)
    wrenches = np.zeros((2, 6))
    wrenches[0, 2], wrenches[1, 2] = 50.0, -200.0
    wrenches[0, 4] = 5.0  # a moment that would move a ZMP divided by the net force
    balance = body.update(_state(body, q, wrenches))
    assert balance.in_contact
    np.testing.assert_allclose(balance.zmp[:2], balance.com[:2])


def test_each_loaded_sole_is_flat_on_its_own_lowest_corner() -> None:
    """A sole flat on a 3 cm step beside one flat on the floor: both flat (each measured from
    its own lowest corner), so the contact point is the ZMP."""
    from models.contact_point import contact_point

    def corners(z: float, y: float) -> list[tuple[float, float, float]]:
        return [(x, y + dy, z) for x in (-0.1, 0.1) for dy in (-0.05, 0.05)]

    cops = [(0.0, 0.1, 0.0), (0.0, -0.1, 0.03)]
    found = contact_point(
        [True, True], [400.0, 400.0], [corners(0.0, 0.1), corners(0.03, -0.1)], cops, (0.01, 0.0, 0.0), 0.005
    )
    assert found.on_ground == ((True,) * 4, (True,) * 4)
    assert found.point == (0.01, 0.0, 0.0)

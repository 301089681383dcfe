"""Simulate one episode of the fault protocol under the standing QP and record it at 40 Hz."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from controller.gains import gains_for
from controller.loop import ControlLoop
from controller.standing_qp import StandingQP
from models.features import all_features
from models.mujoco_adapter import MujocoStateReader
from models.state import RobotState
from models.whole_body import WholeBodyModel
from robots import load_spec
from robots.errors import InvalidConfigError
from robots.pinocchio_model import standing_configuration
from robots.scene import build_scene
from safety_monitor.domain import HardwareLikeConfig, NoisyActuators, NoisySensors, randomised_scene
from safety_monitor.protocol import EpisodeSpec, FaultProtocol
from safety_monitor.schema import SCALAR_COLUMNS, vector_columns


@dataclass(frozen=True)
class Trajectory:
    """One recorded episode: columns (name -> array, one row per sample) and metadata."""

    columns: dict[str, np.ndarray]
    meta: dict[str, object]


@lru_cache(maxsize=4)
def _whole_body(robot: str) -> WholeBodyModel:
    return WholeBodyModel(load_spec(robot))


def _streams(seed: int) -> list[np.random.Generator]:
    # Independent streams for the plant, the sensors, the actuators and the recorder's noise.
    return [np.random.default_rng(s) for s in np.random.SeedSequence([seed, 7]).spawn(4)]


class _Recorder:
    """Samples the state every 1 / sample_rate_hz [s] of plant time."""

    def __init__(self, robot: str, reader: MujocoStateReader, period_s: float, noise: NoisySensors | None) -> None:
        self.body = _whole_body(robot)
        self.reader = reader
        self.period_s = period_s
        self.noise = noise
        self.rows: list[np.ndarray] = []
        self.vectors: dict[str, list[np.ndarray]] = {k: [] for k in vector_columns(self.body.nq, self.body.nv)}
        self.next_s = 0.0
        spec = self.body.spec
        self._sagittal_tau = np.array([self.body.joint_index(j) for j in spec.sagittal_joints])
        self._frontal_tau = np.array([self.body.joint_index(j) for j in spec.frontal_joints])
        self.force = np.zeros(3)

    def sample(self, loop: ControlLoop) -> None:
        data = loop.data
        if data.time + 1e-9 < self.next_s:
            return
        self.next_s += self.period_s
        state = self.reader.read(data)
        if self.noise is not None:  # hardware-like: record what the sensors give
            q, v = state.q.copy(), state.v.copy()
            c, rng = self.noise.config, self.noise.rng
            q[7:] += rng.normal(0.0, c.joint_position_noise_rad, len(q) - 7)
            v[6:] += rng.normal(0.0, c.joint_velocity_noise_radps, len(v) - 6)
            state = RobotState(state.time_s, q, v, state.sole_wrenches, state.tau)
        balance = self.body.update(state, validate=False)
        features = all_features(balance, state.tau[self._sagittal_tau], state.tau[self._frontal_tau])
        extra = (
            float(balance.com[2]),
            balance.zmp_margin_m,
            balance.capture_point_margin_m,
            *self.force,
        )
        self.rows.append(np.concatenate(((state.time_s,), features, extra)))
        vectors = self.vectors
        vectors["q"].append(state.q)
        vectors["v"].append(state.v)
        vectors["tau"].append(state.tau)
        vectors["sole_wrenches"].append(state.sole_wrenches.ravel())
        vectors["com"].append(balance.com)
        vectors["zmp"].append(balance.zmp)
        vectors["capture_point"].append(balance.capture_point)
        vectors["contact_point"].append(balance.contact_point)

    def columns(self, episode_index: int) -> dict[str, np.ndarray]:
        table = np.array(self.rows)
        out: dict[str, np.ndarray] = {
            "episode_index": np.full(len(table), episode_index, dtype=np.int64),
            "frame_index": np.arange(len(table), dtype=np.int64),
        }
        for i, name in enumerate(SCALAR_COLUMNS):
            out[name] = table[:, i]
        for name, rows in self.vectors.items():
            out[name] = np.array(rows)
        return out


# "Going down": CoM under this fraction of its height at the start (safe Talos episodes stay
# above 0.97) or sinking faster than SINKING_MPS over the last 20 ms.
DOWN_FRACTION = 0.95
SINKING_MPS = 0.1


def _going_down(loop: ControlLoop) -> bool:
    heights, times = loop.record.com_height_m, loop.record.time_s
    if heights[-1] < DOWN_FRACTION * heights[0]:
        return True
    back = next((k for k in range(len(times) - 1, -1, -1) if times[-1] - times[k] >= 0.02), 0)
    span = times[-1] - times[back]
    return span > 0 and (heights[back] - heights[-1]) / span > SINKING_MPS


def simulate_episode(robot: str, protocol: FaultProtocol, episode: EpisodeSpec) -> Trajectory:
    """Run ``episode`` and record it. Deterministic: the same episode gives the same arrays."""
    spec = load_spec(robot)
    if protocol.robot != spec.name:
        raise InvalidConfigError(f"protocol is for {protocol.robot!r}, not {robot!r}", "robot")
    scene = build_scene(spec)
    plant_rng, sensor_rng, actuator_rng, record_rng = _streams(episode.seed)
    sensors = actuators = None
    domain_info: dict[str, float] = {}
    if episode.domain == "hardware-like":
        config = HardwareLikeConfig()
        scene, domain_info = randomised_scene(scene, config, plant_rng)
        sensors = NoisySensors(config, sensor_rng, len(scene.joint_names))
        actuators = NoisyActuators(config, actuator_rng)
    controller = StandingQP(spec, gains_for(spec.name))
    loop = ControlLoop(scene, controller, sensors=sensors, actuators=actuators)
    loop.reset(standing_configuration(spec, controller.model))
    pushes = (episode.warmup, *episode.faults)
    names = [p.body or protocol.body or spec.torso_link for p in pushes]
    bodies = [int(mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, n)) for n in names]
    for name, body in zip(names, bodies, strict=True):
        if body < 0:
            raise InvalidConfigError(f"robot {robot!r} has no body {name!r}", "body")
    noise = NoisySensors(HardwareLikeConfig(), record_rng, len(scene.joint_names)) if sensors else None
    recorder = _Recorder(spec.name, loop.reader, 1.0 / protocol.sample_rate_hz, noise)

    def disturbance(t: float) -> tuple[int, np.ndarray] | None:
        for push, body in zip(pushes, bodies, strict=True):
            if push.start_s <= t < push.end_s:
                recorder.force = push.force(t)
                return body, recorder.force
        recorder.force = np.zeros(3)
        return None

    fall: list[float] = []

    def stop(lp: ControlLoop) -> bool:
        if not fall and lp.record.com_height_m[-1] < spec.fall_height_m:
            fall.append(lp.record.time_s[-1])
        return bool(fall) and lp.data.time >= fall[0] + protocol.after_fall_s

    recorder.sample(loop)
    loop.run(episode.end_s + protocol.settle_s, disturbance, stop, on_plant_step=recorder.sample)
    # A robot still going down when the settling time is over has no outcome yet: a slow topple
    # (seen: CoM at 0.80 m of 0.88 m, sinking at 1.1-1.5 m/s, 3 s after an arm push) would be
    # labelled safe. Such an episode runs on until it falls or the extension is over.
    extended = not fall and _going_down(loop)
    if extended and protocol.undecided_s > 0:
        loop.run(protocol.undecided_s, disturbance, stop, on_plant_step=recorder.sample)
    first = episode.faults[0]
    meta: dict[str, object] = {
        "episode_index": episode.index,
        "robot": spec.name,
        "domain": episode.domain,
        "seed": episode.seed,
        "fault_type": episode.fault_type,
        "directions": protocol.directions,
        # The last fault's (the one that decides the outcome): the per-sector and per-link tables.
        "direction_deg": episode.faults[-1].direction_deg,
        "body": names[-1],
        "warmup_force_n": episode.warmup.force_n,
        "warmup_direction_deg": episode.warmup.direction_deg,
        "fault_directions_deg": [f.direction_deg for f in episode.faults],
        "fault_bodies": names[1:],
        "warmup_time_s": episode.warmup.start_s,
        "fault_kinds": [f.kind for f in episode.faults],
        "fault_forces_n": [f.force_n for f in episode.faults],
        "fault_times_s": [f.start_s for f in episode.faults],
        "fault_end_times_s": [f.end_s for f in episode.faults],
        "fault_time_s": first.start_s,
        "recorded_fault_time_s": episode.recorded_fault_time_s,
        "fell": bool(fall),
        "fall_time_s": fall[0] if fall else None,
        "extended": extended,
        "solver_failures": loop.counters.solver_failures,
        "frames": len(recorder.rows),
        **{f"domain_{k}": v for k, v in domain_info.items()},
    }
    return Trajectory(recorder.columns(episode.index), meta)

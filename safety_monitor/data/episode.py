"""Simulate one episode of the fault protocol under the standing QP and record it at 40 Hz."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from controller.loop import ControlLoop
from controller.plugins import Tick
from controller.state_source import EstimatedState
from models.features import ALL_FEATURES, all_features
from models.state import RobotState
from models.whole_body import WholeBodyModel
from robots import load_spec
from robots.errors import InvalidConfigError
from robots.scene import build_scene
from safety_monitor.data.domain import HardwareLikeConfig, NoisyActuators, NoisySensors, randomised_scene
from safety_monitor.data.protocol import EpisodeSpec, FaultProtocol
from safety_monitor.data.runner import PushSchedule, RunRules, run_pushes
from safety_monitor.data.schema import SCALAR_COLUMNS, vector_columns

# A recorded row: the time, the features, then the other scalars; written out in SCALAR_COLUMNS' order.
_ROW = ("time_s", *ALL_FEATURES, "com_height_m", "zmp_margin_m", *(f"applied_force_{a}_n" for a in "xyz"))
_ROW_INDEX = {name: i for i, name in enumerate(_ROW)}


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
    """Samples the state every 1 / sample_rate_hz [s] of plant time.

    On the true state it samples after plant steps (``sample``); on the estimate it is a loop
    plugin (``on_tick``): it records the state the tick's controller and monitor saw, at the first
    tick of each period, and the simulator's truth at that tick beside it.
    """

    name = "recorder"

    def __init__(self, robot: str, period_s: float, noise: NoisySensors | None, estimated: bool = False) -> None:
        self.body = _whole_body(robot)
        self.estimated = estimated
        self._truth_data = self.body.model.createData()
        self._loop: ControlLoop | None = None
        self.period_s = period_s
        self.noise = noise
        self.rows: list[np.ndarray] = []
        self.vectors: dict[str, list[np.ndarray]] = {
            k: [] for k in vector_columns(self.body.nq, self.body.nv, estimated)
        }
        self.next_s = 0.0
        spec = self.body.spec
        self._sagittal_tau = np.array([self.body.joint_index(j) for j in spec.sagittal_joints])
        self._frontal_tau = np.array([self.body.joint_index(j) for j in spec.frontal_joints])
        self.schedule: PushSchedule | None = None  # the pushes, for the applied force column

    def start(self, loop: ControlLoop, schedule: PushSchedule) -> None:
        """The run starts: record the applied force from ``schedule``, sample the first state."""
        self.schedule = schedule
        self._loop = loop
        if not self.estimated:
            self.sample(loop)

    def sample(self, loop: ControlLoop) -> None:
        """Plant-step hook (true state)."""
        if self.estimated:
            return
        data = loop.data
        if data.time + 1e-9 < self.next_s:
            return
        self.next_s += self.period_s
        state = loop.reader.read(data)
        if self.noise is not None:  # hardware-like: record what the sensors give
            q, v = state.q.copy(), state.v.copy()
            c, rng = self.noise.config, self.noise.rng
            q[7:] += rng.normal(0.0, c.joint_position_noise_rad, len(q) - 7)
            v[6:] += rng.normal(0.0, c.joint_velocity_noise_radps, len(v) - 6)
            state = RobotState(state.time_s, q, v, state.sole_wrenches, state.tau)
        self._record(state)

    def on_tick(self, tick: Tick) -> None:
        """Loop plugin (estimated state): the tick's estimate, and the truth beside it."""
        if not self.estimated or tick.time_s + 1e-9 < self.next_s:
            return
        self.next_s += self.period_s
        loop = self._loop
        assert loop is not None, "start() must run first"
        self._record(tick.state())
        true_q = loop.reader.configuration(loop.data)
        true_v = loop.reader.velocity(loop.data)
        self.vectors["true_q"].append(true_q)
        self.vectors["true_v"].append(true_v)
        self.vectors["true_com"].append(pin.centerOfMass(self.body.model, self._truth_data, true_q).copy())

    def _record(self, state: RobotState) -> None:
        balance = self.body.update(state, validate=False)
        features = all_features(balance, state.tau[self._sagittal_tau], state.tau[self._frontal_tau])
        extra = (
            float(balance.com[2]),
            balance.zmp_margin_m,
            *(self.schedule.force if self.schedule is not None else np.zeros(3)),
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
        for name in SCALAR_COLUMNS:
            out[name] = table[:, _ROW_INDEX[name]]
        for name, rows in self.vectors.items():
            out[name] = np.array(rows)
        return out


def simulate_episode(robot: str, protocol: FaultProtocol, episode: EpisodeSpec) -> Trajectory:
    """Run ``episode`` and record it. Deterministic: the same episode gives the same arrays."""
    spec = load_spec(robot)
    if protocol.robot != spec.name:
        raise InvalidConfigError(f"protocol is for {protocol.robot!r}, not {robot!r}", "robot")
    scene = build_scene(spec)
    plant_rng, sensor_rng, actuator_rng, record_rng = _streams(episode.seed)
    sensors = actuators = None
    domain_info: dict[str, float] = {}
    config = HardwareLikeConfig()
    if episode.domain == "hardware-like":
        scene, domain_info = randomised_scene(scene, config, plant_rng)
        actuators = NoisyActuators(config, actuator_rng)
    estimated = episode.state == "estimated"
    source = EstimatedState(scene, config.sensors, sensor_rng, track_errors=False) if estimated else None
    if episode.domain == "hardware-like" and not estimated:
        sensors = NoisySensors(config, sensor_rng, len(scene.joint_names))
    pushes = (episode.warmup, *episode.faults)
    noise = NoisySensors(config, record_rng, len(scene.joint_names)) if sensors else None
    recorder = _Recorder(spec.name, 1.0 / protocol.sample_rate_hz, noise, estimated)
    run = run_pushes(
        spec,
        pushes,
        default_body=protocol.body,
        rules=RunRules(protocol.settle_s, protocol.after_fall_s, protocol.undecided_s),
        sole_release=protocol.sole_release,
        scene=scene,
        sensors=sensors,
        actuators=actuators,
        state_source=source,
        plugins=(recorder,) if estimated else (),
        on_start=recorder.start,
        on_plant_step=recorder.sample,
    )
    names, loop = run.body_names, run.loop
    first = episode.faults[0]
    meta: dict[str, object] = {
        "episode_index": episode.index,
        "robot": spec.name,
        "domain": episode.domain,
        "state": episode.state,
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
        "fell": run.fell,
        "fall_time_s": run.fall_time_s,
        "extended": run.extended,
        "solver_failures": loop.counters.solver_failures,
        "frames": len(recorder.rows),
        **{f"domain_{k}": v for k, v in domain_info.items()},
    }
    return Trajectory(recorder.columns(episode.index), meta)

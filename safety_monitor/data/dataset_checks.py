"""What a loaded data set must satisfy beyond its shards' schema: the checks behind every load.

:func:`safety_monitor.data.dataset.read_shard` checks each shard's columns, finite values under
:data:`MAX_MAGNITUDE` (1e300 in a column made the CNN's output NaN, read as "no alarm") and
monotonic time. A set can still be garbage that trains and evaluates silently: a joint ten
radians past its stop, a shard listed twice (read twice), samples at another rate than
``info.json`` says, an episode labelled safe whose CoM went under the fall level.
:func:`check_dataset` refuses these, naming the shard, episode and field.
"""

from __future__ import annotations

import itertools

import numpy as np
import pyarrow as pa

from models.plausibility import StateBounds
from robots import load_spec
from robots.errors import SafetyMonitorError
from robots.numbers import finite_float
from robots.pinocchio_model import build_pinocchio_model
from robots.spec import RobotSpec
from safety_monitor.data.protocol import FAULT_TYPES, episode_seeds

# Any recorded scalar past this is no physical quantity of a standing robot (m, rad, N, N m, s);
# read_shard checks it with the finite values, in the same pass.
MAX_MAGNITUDE = 1e7
# Samples of one episode are 1/fps apart to within this fraction (measured: 0.024-0.026 s at
# 40 Hz, the control tick's 1-2 ms jitter).
PERIOD_TOLERANCE = 0.1
# ... and their mean step is the period to within this fraction (measured: 0.025 s to 0.1 %).
MEAN_PERIOD_TOLERANCE = 0.01
# A fall's recorded time and the first sample under the fall level agree to within one sample
# period plus this [s] (measured: at most 0.029 s at 40 Hz).
FALL_TIME_SLACK_S = 0.01
# The recorded CoM is the nominal model's; the fall rule reads the (in the hardware-like domain,
# mass-randomised) plant's. Labels are checked against the fall level with this margin [m]
# (seen: a fall 0.07 s before the nominal CoM crossed the level).
FALL_LEVEL_MARGIN_M = 0.05


class DatasetCheckError(SafetyMonitorError):
    """A data set whose contents no model may be trained or evaluated on."""


def column_array(table: pa.Table, name: str) -> np.ndarray:
    """A column as numpy: (rows,) for scalars, (rows, size) for fixed-size lists."""
    col = table.column(name).combine_chunks()
    if pa.types.is_fixed_size_list(col.type):
        return col.flatten().to_numpy().reshape(len(col), col.type.list_size)
    return col.to_numpy()


def check_shard_list(shards: object, where: str) -> list[str]:
    """info.json's shard list: names, each once."""
    if not isinstance(shards, list) or not all(isinstance(s, str) for s in shards):
        raise DatasetCheckError(f"{where}: shards must be a list of file names", "shards")
    seen: set[str] = set()
    for name in shards:
        if name in seen:
            raise DatasetCheckError(f"{where}: shard {name} is listed twice", "shards")
        seen.add(name)
    return list(shards)


def check_dataset(
    info: dict[str, object], episodes: list[dict[str, object]], table: pa.Table, where: str, whole: bool = True
) -> None:
    """Raise :class:`DatasetCheckError` on the first thing no model may be trained on; ``whole``:
    ``episodes`` are the set's, all of them (not one shard's), checked against its seed and counts."""
    robot = info.get("robot")
    if not isinstance(robot, str):
        raise DatasetCheckError(f"{where}: info.json has no robot", "robot")
    spec = load_spec(robot)
    fps = info.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not 0 < fps <= 1000:
        raise DatasetCheckError(f"{where}: fps must be a sample rate in (0, 1000] Hz, got {fps!r}", "fps")
    protocol = info.get("protocol")
    rate = protocol.get("sample_rate_hz") if isinstance(protocol, dict) else None
    if rate is not None and rate != fps:  # a model trained on it samples at fps
        raise DatasetCheckError(f"{where}: fps {fps!r} is not the protocol's sample_rate_hz {rate!r}", "fps")
    if whole:
        _check_identity(info, episodes, where)
    _check_states(spec, table, where)
    for e in episodes:  # a set is of one domain and one state (the loader and the labels assume it)
        for key, default in (("domain", None), ("state", "true")):
            if key in info and e.get(key, default) != info[key]:
                raise DatasetCheckError(
                    f"{where}: episode {e.get('episode_index')} has {key} {e.get(key)!r}, info.json {info[key]!r}",
                    key,
                )
    _check_episodes(spec.fall_height_m, float(fps), episodes, table, where)


def _check_identity(info: dict[str, object], episodes: list[dict[str, object]], where: str) -> None:
    """One robot and one direction protocol throughout, and the episodes the set's seed and
    counts draw, in their order: an episode copied from another set (another seed's shard kept by
    a resume) or an info.json edited no longer reproduces what it holds."""
    protocol = info.get("protocol")
    for key in ("robot", "directions"):
        stated = protocol.get(key) if isinstance(protocol, dict) else None
        if stated != info.get(key):
            raise DatasetCheckError(f"{where}: protocol.{key} {stated!r} is not info.json's {info.get(key)!r}", key)
        for e in episodes:
            if e.get(key) != info.get(key):
                raise DatasetCheckError(
                    f"{where}: episode {e.get('episode_index')} has {key} {e.get(key)!r}, info.json {info.get(key)!r}",
                    key,
                )
    seed, counts = info.get("seed"), info.get("counts")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise DatasetCheckError(f"{where}: seed must be a non-negative integer, got {seed!r}", "seed")
    if not isinstance(counts, dict):
        raise DatasetCheckError(f"{where}: counts must map fault types to numbers, got {counts!r:.60}", "counts")
    kinds = [k for k in FAULT_TYPES for _ in range(int(counts.get(k) or 0))]
    seeds = episode_seeds(seed, len(episodes))
    for i, e in enumerate(episodes):
        number = e.get("episode_index")
        if number != i:
            raise DatasetCheckError(
                f"{where}: episode {number!r} stands at place {i}: the episodes are numbered 0, 1, ... in order",
                "episode_index",
            )
        if i < len(kinds) and e.get("fault_type") != kinds[i]:
            raise DatasetCheckError(
                f"{where}: episode {i} has fault_type {e.get('fault_type')!r}, the counts {counts} put "
                f"{kinds[i]!r} there",
                "fault_type",
            )
        if e.get("seed") != seeds[i]:
            raise DatasetCheckError(
                f"{where}: episode {i} has seed {e.get('seed')!r}, the set's seed {seed} draws {seeds[i]} for it",
                "seed",
            )


def _check_states(spec: RobotSpec, table: pa.Table, where: str) -> None:
    """Every recorded state through the monitor's plausibility gate (models.plausibility)."""
    bounds = StateBounds(build_pinocchio_model(spec))
    robot = spec.name
    q, v, w, tau = (column_array(table, n) for n in ("q", "v", "sole_wrenches", "tau"))
    if q.ndim != 2 or q.shape[1] != bounds.nq or v.shape[1] != bounds.nv:
        raise DatasetCheckError(f"{where}: q and v are not {robot}'s ({bounds.nq}, {bounds.nv})", "q")
    reason = bounds.first_violation(q, v, w.reshape(len(w), 2, 6), tau)
    if reason is not None:
        row, why = reason
        episode = int(column_array(table, "episode_index")[row])
        raise DatasetCheckError(f"{where}: episode {episode}, row {row}: {why}", why.split(":")[0].split()[-1])


def _check_episodes(
    fall_height_m: float, fps: float, episodes: list[dict[str, object]], table: pa.Table, where: str
) -> None:
    """Sample spacing and fall labels of each episode against its recorded CoM height."""
    index = column_array(table, "episode_index")
    time_s = column_array(table, "time_s")
    # The truth's CoM where the set ran on an estimate: the labels come from the simulator.
    com = column_array(table, "true_com" if "true_com" in table.column_names else "com")[:, 2]
    period = 1.0 / fps
    same = index[1:] == index[:-1]
    steps = np.diff(time_s)[same]
    if steps.size and (np.abs(steps - period) > PERIOD_TOLERANCE * period).any():
        k = int(np.argmax(np.abs(steps - period)))
        raise DatasetCheckError(
            f"{where}: samples {steps[k]:.4f} s apart, info.json says {fps:g} Hz ({period:.4f} s)", "fps"
        )
    # The tolerance is the ticks' jitter about the grid; the grid itself is the period (the mean
    # step to 1 %: an fps 7 % off passed the per-sample check; the mean, not the median, as 40 Hz
    # samples of 500 Hz ticks alternate 24 and 26 ms).
    if steps.size and abs(float(np.mean(steps)) - period) > MEAN_PERIOD_TOLERANCE * period:
        raise DatasetCheckError(
            f"{where}: samples {float(np.mean(steps)):.4f} s apart on average, info.json says {fps:g} Hz "
            f"({period:.4f} s)",
            "fps",
        )
    starts = np.concatenate([[0], np.nonzero(~same)[0] + 1, [len(index)]])
    rows = {int(index[a]): (int(a), int(b)) for a, b in itertools.pairwise(starts)}
    for e in episodes:
        number = int(e["episode_index"])  # type: ignore[call-overload]
        if number not in rows:
            raise DatasetCheckError(f"{where}: episode {number} has no rows", "episode_index")
        a, b = rows[number]
        height, times = com[a:b], time_s[a:b]
        _check_episode_fields(e, number, float(times[0]), float(times[-1]), period, where)
        fell, fall_time = bool(e.get("fell")), e.get("fall_time_s")
        lowest = float(height.min())
        if fell and not lowest < fall_height_m + FALL_LEVEL_MARGIN_M:
            raise DatasetCheckError(
                f"{where}: episode {number} is labelled 'fell' but its CoM stays above the fall level "
                f"({lowest:.3f} m at the lowest, level {fall_height_m} m)",
                "fell",
            )
        if not fell and not lowest > fall_height_m - FALL_LEVEL_MARGIN_M:
            raise DatasetCheckError(
                f"{where}: episode {number} is labelled 'did not fall' but its CoM went down to {lowest:.3f} m, "
                f"under the fall level {fall_height_m} m",
                "fell",
            )
        if fell:
            slack = period + FALL_TIME_SLACK_S
            high = np.nonzero(height < fall_height_m + FALL_LEVEL_MARGIN_M)[0]
            low = np.nonzero(height < fall_height_m - FALL_LEVEL_MARGIN_M)[0]
            # Too late: after the first sample under the band, or (a CoM that stays inside the
            # band: no such sample) after the last sample in it, where it could have crossed.
            latest = float(times[low[0]]) if low.size else float(times[high[-1]])
            if (
                not isinstance(fall_time, int | float)
                or float(times[high[0]]) > fall_time + slack
                or latest < fall_time - slack
            ):
                raise DatasetCheckError(
                    f"{where}: episode {number} fell at {fall_time!r} s by its label, its CoM first under "
                    f"{fall_height_m} m at {float(times[high[0]]):.3f} s",
                    "fall_time_s",
                )


def _check_episode_fields(
    e: dict[str, object], number: int, start_s: float, end_s: float, period_s: float, where: str
) -> None:
    """The metadata fields the windows, labels and tables read, each present, of its type and
    finite: a NaN fall time dropped a fall's windows (counted as a miss), a NaN onset dropped
    every window, one before the recording labelled the warm-up push a fault."""

    def refuse(field: str, why: str) -> None:
        raise DatasetCheckError(f"{where}: episode {number}: {field} {why}, got {e.get(field)!r:.60}", field)

    if not isinstance(e.get("fell"), bool):
        refuse("fell", "must be true or false")
    if e.get("fault_type") not in FAULT_TYPES:
        refuse("fault_type", f"must be one of {', '.join(FAULT_TYPES)}")
    for field in ("domain", "body"):
        if not isinstance(e.get(field), str):
            refuse(field, "must be a string")
    for field in ("fault_time_s", "recorded_fault_time_s", "direction_deg"):
        value = e.get(field)
        if finite_float(value) is None:
            refuse(field, "must be a finite number")
    for field in ("fault_time_s", "recorded_fault_time_s"):
        value = float(e[field])  # type: ignore[arg-type]
        if not start_s - period_s <= value <= end_s:
            refuse(field, f"must fall within the episode's samples ({start_s:.3f}-{end_s:.3f} s)")
    times = e.get("fault_times_s")
    if times is not None and not (isinstance(times, list) and times and times[0] == e["fault_time_s"]):
        refuse("fault_times_s", "must be a list that starts with fault_time_s")
    fall = e.get("fall_time_s")
    if e["fell"] and finite_float(fall) is None:
        refuse("fall_time_s", "must be a finite number for an episode that fell")
    if not e["fell"] and fall is not None:
        refuse("fall_time_s", "must be null for an episode that did not fall")

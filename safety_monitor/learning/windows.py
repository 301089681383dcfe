"""Sliding windows and labels, as in the paper: 10 samples at 40 Hz ending at each sample.

Labels: 1 for a window of an unsafe (falling) episode ending at or after the fault onset (for an
intermittent episode, the first fault's), 0 for every window of a safe episode and for windows of
unsafe episodes ending before the onset. The lead time of a window is the fall time minus the
window's end time (infinite for a safe episode); windows ending after the fall are dropped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from models.dcm_frame import DcmFrame
from robots.errors import InvalidConfigError
from safety_monitor.data.dataset import Dataset

WINDOW = 10


@dataclass(frozen=True)
class Episode:
    """The feature matrix of one episode and what is known about it."""

    index: int
    fault_type: str
    domain: str
    time_s: np.ndarray  # (T,)
    features: np.ndarray  # (T, F)
    com_height_m: np.ndarray  # (T,)
    fault_time_s: float  # true onset (first fault)
    recorded_fault_time_s: float  # as logged (differs in hardware-like data)
    fell: bool
    fall_time_s: float | None
    extras: dict[str, np.ndarray]  # other columns the baselines use
    direction_deg: float = 0.0  # azimuth of the (last) fault [deg]
    body: str = ""  # the link the (last) fault pushed


@dataclass(frozen=True)
class Windows:
    """Windows of several episodes. x: (N, WINDOW, F) float32."""

    x: np.ndarray
    label: np.ndarray  # (N,) 0 or 1
    lead_time_s: np.ndarray  # (N,) inf for safe episodes
    end_time_s: np.ndarray  # (N,)
    episode: np.ndarray  # (N,) position in the episode list


BASELINE_COLUMNS = ("com_height_m", "capture_point_margin_m", "zmp_margin_m")


def episode_from_columns(
    columns: dict[str, np.ndarray], meta: dict[str, object], feature_names: Sequence[str]
) -> Episode:
    """One episode from its recorded columns (one row per sample) and its metadata."""
    missing = [f for f in (*feature_names, *BASELINE_COLUMNS) if f not in columns]
    if missing:
        raise InvalidConfigError(f"episode {meta.get('episode_index')} lacks columns {missing}", "features")
    fall = meta["fall_time_s"]
    return Episode(
        index=int(meta["episode_index"]),  # type: ignore[call-overload]
        fault_type=str(meta["fault_type"]),
        domain=str(meta["domain"]),
        time_s=np.asarray(columns["time_s"]),
        features=np.column_stack([columns[f] for f in feature_names]),
        com_height_m=np.asarray(columns["com_height_m"]),
        fault_time_s=float(meta["fault_time_s"]),  # type: ignore[arg-type]
        recorded_fault_time_s=float(meta["recorded_fault_time_s"]),  # type: ignore[arg-type]
        fell=bool(meta["fell"]),
        fall_time_s=None if fall is None else float(fall),  # type: ignore[arg-type]
        extras={c: np.asarray(columns[c]) for c in BASELINE_COLUMNS},
        direction_deg=float(meta["direction_deg"]),  # type: ignore[arg-type]
        body=str(meta["body"]),
    )


def episodes_from(dataset: Dataset, feature_names: Sequence[str]) -> list[Episode]:
    """Every episode of ``dataset`` with ``feature_names`` as its feature columns."""
    missing = [f for f in feature_names if f not in dataset.table.column_names]
    if missing:
        raise InvalidConfigError(f"dataset {dataset.root} lacks features {missing}", "features")
    names = ("episode_index", "time_s", *feature_names, *BASELINE_COLUMNS)
    columns = {name: dataset.table.column(name).to_numpy() for name in dict.fromkeys(names)}
    order = np.argsort(columns["episode_index"], kind="stable")
    columns = {name: values[order] for name, values in columns.items()}
    index = columns["episode_index"]
    bounds = np.flatnonzero(np.diff(index)) + 1
    starts = np.concatenate(([0], bounds))
    ends = np.concatenate((bounds, [len(index)]))
    meta = {int(e["episode_index"]): e for e in dataset.episodes}  # type: ignore[call-overload]
    return [
        episode_from_columns({k: v[a:b] for k, v in columns.items()}, meta[int(index[a])], feature_names)
        for a, b in zip(starts, ends, strict=True)
    ]


def make_windows(
    episodes: Sequence[Episode],
    from_fault: bool,
    subtract_initial: bool = False,
    window: int = WINDOW,
    frame: DcmFrame | None = None,
) -> Windows:
    """All windows of ``episodes``; ``from_fault`` keeps only those ending at or after the onset
    (the paper's training windows for simulated data). ``frame``: each window turned into the DCM's
    frame (:mod:`models.dcm_frame`), from its float32 values, as the monitor does."""
    xs, labels, leads, ends, owners = [], [], [], [], []
    for k, e in enumerate(episodes):
        f = e.features - e.features[0] if subtract_initial else e.features
        if len(f) < window:
            continue
        view = np.lib.stride_tricks.sliding_window_view(f, window, axis=0).transpose(0, 2, 1)
        end = e.time_s[window - 1 :]
        keep = np.ones(len(end), dtype=bool)
        if from_fault:
            keep &= end >= e.fault_time_s - 1e-9
        if e.fell and e.fall_time_s is not None:
            keep &= end <= e.fall_time_s + 1e-9
            lead = e.fall_time_s - end
            label = (end >= e.fault_time_s - 1e-9).astype(np.int64)
        else:
            lead = np.full(len(end), np.inf)
            label = np.zeros(len(end), dtype=np.int64)
        xs.append(view[keep] if frame is None else frame.rotate(view[keep].astype(np.float32), f[0]))
        labels.append(label[keep])
        leads.append(lead[keep])
        ends.append(end[keep])
        owners.append(np.full(int(keep.sum()), k))
    if not xs:
        raise InvalidConfigError("no episode is long enough for one window", "window")
    return Windows(
        np.concatenate(xs).astype(np.float32),
        np.concatenate(labels),
        np.concatenate(leads),
        np.concatenate(ends),
        np.concatenate(owners),
    )


def split_episodes(
    episodes: Sequence[Episode], test_count: int, val_fraction: float, seed: int
) -> tuple[list[Episode], list[Episode], list[Episode]]:
    """Train, validation and test episodes, stratified by (fault type, outcome): exactly
    ``test_count`` episodes for test spread over the strata in proportion (:func:`held_out_counts`),
    then ``val_fraction`` of the rest."""
    if not 0 <= test_count < len(episodes):
        raise InvalidConfigError(f"test_count must be in [0, {len(episodes)})", "test_count")
    if not 0 < val_fraction < 1:
        raise InvalidConfigError("val_fraction must be in (0, 1)", "val_fraction")
    rng = np.random.default_rng(seed)
    strata: dict[tuple[str, bool], list[Episode]] = {}
    for e in episodes:
        strata.setdefault((e.fault_type, e.fell), []).append(e)
    train: list[Episode] = []
    val: list[Episode] = []
    test: list[Episode] = []
    keys = sorted(strata)
    counts = held_out_counts([len(strata[key]) for key in keys], test_count)
    for key, n_test in zip(keys, counts, strict=True):
        members = [strata[key][i] for i in rng.permutation(len(strata[key]))]
        rest = members[n_test:]
        n_val = round(val_fraction * len(rest))
        test.extend(members[:n_test])
        val.extend(rest[:n_val])
        train.extend(rest[n_val:])
    return train, val, test


def held_out_counts(sizes: Sequence[int], test_count: int) -> list[int]:
    """How many of each stratum (of these ``sizes``) are held out, ``test_count`` in all: each
    stratum's share rounded, as every model was split before, where those add up to it (so the
    shipped models' recorded splits stay theirs); else by largest remainder: each share's floor,
    and one more for the strata whose shares lost most to it (ties to the first stratum).
    Rounding alone held out 0 episodes for 1, or 4 for 3, on a small set."""
    total = sum(sizes)
    rounded = [round(test_count * n / total) for n in sizes]
    if sum(rounded) == test_count:
        return rounded
    # In integers: test_count * n / total is floor + remainder / total, exactly.
    floors, remainders = zip(*(divmod(test_count * n, total) for n in sizes), strict=True)
    short = test_count - sum(floors)
    first = sorted(range(len(sizes)), key=lambda k: -remainders[k])[:short]
    return [f + (k in first) for k, f in enumerate(floors)]

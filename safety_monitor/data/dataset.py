"""The on-disk dataset: Parquet shards plus a LeRobot-style ``meta/`` folder. No pickles.

Layout::

    DIR/meta/info.json        format version, robot, domain, fps, features (dtype and shape; the
                              units are in the names), protocol, seed, counts, shards, library version
    DIR/meta/episodes.jsonl   one JSON object per episode (fault type, forces, times, fell, ...)
    DIR/meta/request.json     the generation request and the versions that made it (the code's too)
    DIR/meta/generate.lock    locked by the generate run writing the set (empty of meaning after)
    DIR/data/shard-00000.parquet  rows of several episodes; columns of safety_monitor.data.schema;
                              its episodes' metadata also sits in the file's key-value metadata

pandas, pyarrow or polars read the shards without this package. Each shard is written to a
temporary file and renamed, so a shard on disk is whole or absent; a rerun skips whole shards.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robots import load_spec
from robots.errors import SafetyMonitorError
from robots.numbers import is_integer
from robots.pinocchio_model import build_pinocchio_model
from safety_monitor.atomic_write import atomic_path
from safety_monitor.data.dataset_checks import (
    MAX_MAGNITUDE,
    DatasetCheckError,
    check_dataset,
    check_shard_list,
    column_array,
)
from safety_monitor.data.episode import Trajectory
from safety_monitor.data.schema import INDEX_COLUMNS, READABLE_VERSIONS, SCALAR_COLUMNS, vector_columns

EPISODES_KEY = b"safety_monitor.episodes"
_ARROW_TYPES = {"float64": pa.float64(), "int64": pa.int64()}


class DatasetError(SafetyMonitorError):
    """A dataset or shard that is missing, corrupt, truncated or inconsistent."""


def shard_name(index: int) -> str:
    return f"shard-{index:05d}.parquet"


def features_info(nq: int, nv: int, estimated: bool = False) -> dict[str, dict[str, object]]:
    info: dict[str, dict[str, object]] = {name: {"dtype": "int64", "shape": [1]} for name in INDEX_COLUMNS}
    for name in SCALAR_COLUMNS:
        info[name] = {"dtype": "float64", "shape": [1]}
    for name, size in vector_columns(nq, nv, estimated).items():
        info[name] = {"dtype": "float64", "shape": [size]}
    return info


def _table(trajectories: list[Trajectory]) -> pa.Table:
    arrays: dict[str, pa.Array] = {}
    names = list(trajectories[0].columns)
    for name in names:
        values = np.concatenate([t.columns[name] for t in trajectories])
        if values.ndim == 1:
            arrays[name] = pa.array(values)
        else:
            flat = pa.array(values.ravel())
            arrays[name] = pa.FixedSizeListArray.from_arrays(flat, values.shape[1])
    table = pa.table(arrays)
    episodes = json.dumps([t.meta for t in trajectories]).encode()
    return table.replace_schema_metadata({EPISODES_KEY: episodes})


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(1 << 20):
            digest.update(block)
    return digest.hexdigest()


def write_shard(path: Path, trajectories: list[Trajectory]) -> None:
    """Write ``trajectories`` as one Parquet shard, atomically (temp file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        pq.write_table(_table(trajectories), tmp, compression="zstd")


def read_shard(
    path: Path, features: dict[str, dict[str, object]] | None = None
) -> tuple[pa.Table, list[dict[str, object]]]:
    """Read and validate one shard: schema, finite values, monotonic time per episode."""
    name = path.name
    try:
        table = pq.read_table(path)
    except Exception as exc:
        raise DatasetError(f"shard {name} is corrupt or truncated: {exc}", name) from exc
    metadata = table.schema.metadata or {}
    if EPISODES_KEY not in metadata:
        raise DatasetError(f"shard {name} has no episode metadata", name)
    episodes = _episode_metadata(metadata[EPISODES_KEY], name)
    if features is not None:
        missing = [c for c in features if c not in table.column_names]
        if missing:
            raise DatasetError(f"shard {name} lacks columns {missing}", missing[0])
        extra = [c for c in table.column_names if c not in features]
        if extra:  # the schema is the library's: an undeclared column is no part of the set
            raise DatasetError(f"shard {name} has columns info.json does not declare: {extra}", extra[0])
        for column, spec in features.items():
            col = table.column(column)
            size = int(spec["shape"][0])  # type: ignore[index]
            listed = pa.types.is_fixed_size_list(col.type)
            if (size > 1 and not (listed and col.type.list_size == size)) or (size == 1 and listed):
                # A scalar stored as a list of k loaded as a (rows, k) column (an object-dtype
                # feature matrix for a feature).
                raise DatasetError(
                    f"shard {name}: column {column} is {col.type}, expected "
                    + (f"{size} {spec.get('dtype')}" if size > 1 else f"a scalar {spec.get('dtype')}"),
                    column,
                )
            value_type = col.type.value_type if pa.types.is_fixed_size_list(col.type) else col.type
            expected = _ARROW_TYPES.get(str(spec.get("dtype")))
            if expected is None or value_type != expected:
                raise DatasetError(
                    f"shard {name}: column {column} holds {col.type}, info.json says {spec.get('dtype')}", column
                )
    for column in table.column_names:
        col = table.column(column)
        values = col.combine_chunks()
        if pa.types.is_fixed_size_list(values.type):
            values = values.flatten()
        if pa.types.is_floating(values.type):
            array = values.to_numpy(zero_copy_only=False)
            if array.size and not float(np.abs(array).max()) <= MAX_MAGNITUDE:  # false for NaN too
                if not np.isfinite(array).all():
                    raise DatasetError(f"shard {name}: column {column} has non-finite values", column)
                raise DatasetError(
                    f"shard {name}: column {column} holds {float(np.abs(array).max()):.3g}, past any physical "
                    f"value ({MAX_MAGNITUDE:g})",
                    column,
                )
    for column in ("episode_index", "time_s"):
        if column not in table.column_names:
            raise DatasetError(f"shard {name} has no {column} column", name)
    for column in table.column_names:
        if table.column(column).null_count:
            raise DatasetError(f"shard {name}: column {column} has missing values", name)
    episode = table.column("episode_index").to_numpy()
    time_s = table.column("time_s").to_numpy()
    same = episode[1:] == episode[:-1]
    if np.any(same & (np.diff(time_s) <= 0)):
        raise DatasetError(f"shard {name}: time is not increasing within an episode", name)
    numbers, rows = np.unique(episode, return_counts=True)
    runs = 1 + int(np.count_nonzero(~same)) if len(episode) else 0
    if len(numbers) != runs:
        # An episode's rows in two runs: each run checked apart, the two read as one.
        raise DatasetError(f"shard {name}: an episode's rows are not together", name)
    if "frame_index" in table.column_names:  # 0..n-1 within each episode, as written
        frames = table.column("frame_index").to_numpy()
        starts = np.concatenate([[0], np.nonzero(~same)[0] + 1])
        expected = np.arange(len(frames)) - np.repeat(starts, np.diff(np.append(starts, len(frames))))
        if len(frames) and not np.array_equal(frames, expected):
            row = int(np.argmax(frames != expected))
            raise DatasetError(
                f"shard {name}: frame_index {int(frames[row])} at row {row}, expected {int(expected[row])} "
                "(0, 1, ... within each episode)",
                "frame_index",
            )
    counted = {int(e): int(n) for e, n in zip(numbers, rows, strict=True)}
    if set(counted) != {int(e["episode_index"]) for e in episodes}:  # type: ignore[call-overload]
        raise DatasetError(f"shard {name}: rows and episode metadata disagree", name)
    for e in episodes:
        frames = e.get("frames")  # a truncated episode passed as a shorter, safe one
        if frames is not None and frames != counted[int(e["episode_index"])]:  # type: ignore[call-overload]
            raise DatasetError(
                f"shard {name}: episode {e['episode_index']} has {counted[int(e['episode_index'])]} rows, its "  # type: ignore[call-overload]
                f"metadata says {frames!r} frames",
                "frames",
            )
    return table, episodes


def _episode_metadata(raw: bytes, name: str) -> list[dict[str, object]]:
    """A shard's episode metadata: a JSON list of objects, each with an integer episode_index."""
    try:
        episodes = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"shard {name}: its episode metadata is not valid JSON: {exc}", name) from exc
    if not (isinstance(episodes, list) and all(isinstance(e, dict) for e in episodes)):
        raise DatasetError(f"shard {name}: its episode metadata must be a list of objects", name)
    for e in episodes:
        if not is_integer(e.get("episode_index")):  # "1" and 1 were two episodes, read as one
            raise DatasetError(
                f"shard {name}: an episode's episode_index must be an integer, got {e.get('episode_index')!r:.40}",
                "episode_index",
            )
    return episodes


@dataclass(frozen=True)
class Dataset:
    """A loaded, validated dataset."""

    root: Path
    info: dict[str, object]
    episodes: list[dict[str, object]]
    table: pa.Table

    @property
    def state(self) -> str:
        """What the controller and monitor ran on: "true" or "estimated" (2.0 sets: "true")."""
        return str(self.info.get("state", "true"))

    def episode(self, index: int) -> dict[str, np.ndarray]:
        """One episode's columns as numpy arrays (vectors as 2D arrays); an index the set does not
        hold is refused (it gave empty arrays)."""
        if not any(e.get("episode_index") == index for e in self.episodes):
            raise DatasetError(f"{self.root} holds no episode {index!r}", "episode_index")
        mask = self.table.column("episode_index").to_numpy() == index
        rows = self.table.filter(pa.array(mask))
        return {name: column_array(rows, name) for name in rows.column_names}


def load_dataset(root: str | Path) -> Dataset:
    """Load every shard of a dataset, validating each; a bad shard is reported by name."""
    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise DatasetError(f"{root} has no meta/info.json: not a dataset, or its generation did not finish", "data")
    try:
        info = json.loads(info_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{info_path} is not valid JSON: {exc}", "info") from exc
    if not isinstance(info, dict):
        raise DatasetError(f"{info_path} must hold a JSON object", "info")
    if not isinstance(info.get("format_version"), str):
        raise DatasetError(
            f"{info_path}: format_version must be a string such as {READABLE_VERSIONS[-1]!r}, "
            f"got {info.get('format_version')!r}",
            "format_version",
        )
    if info.get("format_version") not in READABLE_VERSIONS:
        raise DatasetError(
            f"{root}: format {info.get('format_version')!r}, expected {' or '.join(READABLE_VERSIONS)}: regenerate "
            "it with this "
            "library (safety-monitor generate)",
            "format_version",
        )
    features = info.get("features")
    if not isinstance(features, dict):
        raise DatasetError(f"{info_path}: features must be an object of column specs", "features")
    tables, episodes = [], []
    try:
        shards = check_shard_list(info.get("shards"), str(info_path))
    except DatasetCheckError as exc:
        raise DatasetError(str(exc), exc.field) from exc
    checksums = info.get("shard_sha256") or {}  # sets of format 2.0 and early 2.1 have none
    if not isinstance(checksums, dict):
        raise DatasetError(f"{info_path}: shard_sha256 must map shard names to digests", "shard_sha256")
    if checksums and set(checksums) != set(shards):  # one shard listed without its digest goes unchecked
        odd = sorted(set(checksums) ^ set(shards))[0]
        raise DatasetError(f"{info_path}: shards and shard_sha256 disagree about {odd}", "shard_sha256")
    _check_info_fields(info, features, str(info_path))
    features = _library_features(info, features, str(info_path))
    for shard in shards:
        path = root / "data" / shard
        if not path.is_file():
            raise DatasetError(f"shard {shard} is missing from {root / 'data'}", shard)
        expected = checksums.get(shard)
        if expected is not None and file_sha256(path) != expected:
            raise DatasetError(
                f"shard {shard} does not match its shard_sha256 in {info_path}: modified or corrupted after generation",
                shard,
            )
        table, shard_episodes = read_shard(path, features)
        tables.append(table.replace_schema_metadata(None))
        episodes.extend(shard_episodes)
    if not tables:
        raise DatasetError(f"{root} lists no shards", "shards")
    try:
        table = pa.concat_tables(tables)
    except pa.ArrowInvalid as exc:
        raise DatasetError(f"{root}: the shards' schemas differ: {exc}", "shards") from exc
    numbers = [e.get("episode_index") for e in episodes]
    if len(set(numbers)) != len(numbers):
        raise DatasetError(f"{root}: an episode index appears in two shards", "episode_index")
    _check_episode_counts(info, episodes, str(info_path))
    try:
        check_dataset(info, episodes, table, str(root))
    except DatasetCheckError as exc:
        raise DatasetError(str(exc), exc.field) from exc
    _check_episode_list(root / "meta" / "episodes.jsonl", episodes)
    return Dataset(root, info, episodes, table)


def _check_episode_list(path: Path, episodes: list[dict[str, object]]) -> None:
    """meta/episodes.jsonl, which pandas or polars users read without this package, must say
    what the shards' metadata says (a set whose two records disagree is refused, not half-used);
    a set without one, as early ones were written, is read from its shards."""
    if not path.is_file():
        return
    try:
        listed = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path} is not JSON Lines: {exc}", "episodes.jsonl") from exc
    if listed != episodes:
        k = next(
            (k for k, (a, b) in enumerate(zip(listed, episodes, strict=False)) if a != b),
            min(len(listed), len(episodes)),
        )
        raise DatasetError(
            f"{path} disagrees with the shards' episode metadata at its entry {k} ({len(listed)} entries, the "
            f"shards hold {len(episodes)} episodes)",
            "episodes.jsonl",
        )


def _check_info_fields(info: dict[str, object], features: dict[str, object], where: str) -> None:
    """The fields of info.json that loading reads, each of the type it must be."""
    for name, spec in features.items():
        shape = spec.get("shape") if isinstance(spec, dict) else None
        if not (isinstance(shape, list) and len(shape) == 1 and isinstance(shape[0], int) and shape[0] > 0):
            raise DatasetError(f"{where}: features.{name}.shape must be [size], got {shape!r}", "features")
    for name, allowed in (("state", ("true", "estimated")), ("domain", ("nominal", "hardware-like"))):
        value = info.get(name, "true" if name == "state" else None)  # 2.0 sets have no state
        if value not in allowed:
            raise DatasetError(f"{where}: {name} must be one of {', '.join(allowed)}, got {value!r}", name)


def _library_features(info: dict[str, object], features: dict[str, object], where: str) -> dict[str, dict[str, object]]:
    """info.json's columns against this library's for its robot and state: the shards are checked
    against the library's (an info.json whose features said {} switched every check off)."""
    robot = info.get("robot")
    if not isinstance(robot, str):
        raise DatasetError(f"{where}: robot must be a robot's name, got {robot!r}", "robot")
    try:
        model = build_pinocchio_model(load_spec(robot))
    except SafetyMonitorError as exc:
        raise DatasetError(f"{where}: robot {robot!r}: {exc}", "robot") from exc
    expected = features_info(model.nq, model.nv, info.get("state", "true") == "estimated")
    for name in sorted(set(expected) | set(features)):
        if features.get(name) != expected.get(name):
            raise DatasetError(
                f"{where}: features.{name} is {features.get(name)!r}, this library's {robot} sets have "
                f"{expected.get(name)!r}",
                "features",
            )
    return expected


def _check_episode_counts(info: dict[str, object], episodes: list[dict[str, object]], where: str) -> None:
    """What info.json says the set holds against what its shards hold: a shard dropped from the
    list, or counts edited, would otherwise pass as a smaller or other set."""
    stated = info.get("episodes")
    if stated != len(episodes):
        raise DatasetError(f"{where}: episodes says {stated!r}, the shards hold {len(episodes)}", "episodes")
    counts = info.get("counts")
    found: dict[str, int] = {}
    for e in episodes:
        found[str(e.get("fault_type"))] = found.get(str(e.get("fault_type")), 0) + 1
    if not isinstance(counts, dict) or {k: v for k, v in counts.items() if v} != found:
        raise DatasetError(f"{where}: counts says {counts!r}, the shards hold {found}", "counts")


def named_sets(sets: object, field: str) -> list[tuple[str, Dataset]]:
    """``sets`` as a list of (name, Dataset) pairs, the form every evaluation and calibration
    takes (the name labels the set's row in a report); anything else refused naming ``field``."""
    if isinstance(sets, Dataset) or (isinstance(sets, tuple) and len(sets) == 2 and isinstance(sets[1], Dataset)):
        raise DatasetError(f"{field}: give a list of (name, Dataset) pairs, e.g. [('test', dataset)]", field)
    if isinstance(sets, str | bytes) or not hasattr(sets, "__iter__"):
        raise DatasetError(f"{field}: give a list of (name, Dataset) pairs, got {type(sets).__name__}", field)
    pairs: list[tuple[str, Dataset]] = []
    for item in sets:
        if not (isinstance(item, tuple | list) and len(item) == 2 and isinstance(item[0], str)):
            raise DatasetError(f"{field}: each entry must be a (name, Dataset) pair, got {item!r:.80}", field)
        if not isinstance(item[1], Dataset):
            what = type(item[1]).__name__
            raise DatasetError(f"{field}: {item[0]!r} is a {what}, not a Dataset (load_dataset)", field)
        if any(name == item[0] for name, _ in pairs):  # the second would replace the first's row
            raise DatasetError(f"{field}: two sets named {item[0]!r}; give each its own name", field)
        pairs.append((item[0], item[1]))
    return pairs

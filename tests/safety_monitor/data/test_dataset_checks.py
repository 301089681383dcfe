"""Data sets are checked whole on load: garbage that would train or evaluate silently is refused."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robots import load_spec
from safety_monitor.data.dataset import EPISODES_KEY, DatasetError, file_sha256, load_dataset
from safety_monitor.data.generate import GenerationRequest, generate
from safety_monitor.learning.evaluate import evaluate
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.predictor_files import PredictorFileError, load_predictor, save_predictor

FAST = {"fault_delay_s": (0.3, 0.5), "settle_s": 0.5, "warmup_time_s": 0.1}


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("clean")
    # Forces over the threshold for some: both labels occur.
    request = GenerationRequest(
        "talos", {"abrupt": 3, "incipient": 1}, out, seed=3, shard_size=2, protocol_overrides=FAST
    )
    generate(request, workers=1, progress=False)
    return out


def _copy(clean: Path, tmp_path: Path) -> Path:
    out = tmp_path / "copy"
    shutil.copytree(clean, out)
    return out


def _rewrite_shard(root: Path, change: Callable[[pa.Table], pa.Table], episodes=None, shard: int = 0) -> None:  # type: ignore[no-untyped-def]
    path = root / "data" / f"shard-{shard:05d}.parquet"
    table = pq.read_table(path)
    metadata = dict(table.schema.metadata)
    if episodes is not None:
        metadata[EPISODES_KEY] = json.dumps(episodes(json.loads(metadata[EPISODES_KEY]))).encode()
    table = change(table.replace_schema_metadata(None))
    pq.write_table(table.replace_schema_metadata(metadata), path)
    # As whoever rewrote the shard would: its checksum made anew, so the content checks are reached.
    info = json.loads((root / "meta" / "info.json").read_text())
    info["shard_sha256"][path.name] = file_sha256(path)
    (root / "meta" / "info.json").write_text(json.dumps(info))


def test_a_shard_changed_after_generation_is_refused_by_its_checksum(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)
    _rewrite_shard(root, _set_vector("v", 5, 10, 0.5))  # plausible, finite: only the checksum sees it
    info = json.loads((root / "meta" / "info.json").read_text())
    info["shard_sha256"]["shard-00000.parquet"] = "0" * 64
    (root / "meta" / "info.json").write_text(json.dumps(info))
    _refused(root, "shard-00000.parquet", "does not match its shard_sha256")


def _set_vector(name: str, row: int, index: int, value: float) -> Callable[[pa.Table], pa.Table]:
    def change(table: pa.Table) -> pa.Table:
        col = table.column(name).combine_chunks()
        values = col.flatten().to_numpy().reshape(len(col), col.type.list_size).copy()
        values[row, index] = value
        array = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), col.type.list_size)
        return table.set_column(table.column_names.index(name), name, array)

    return change


def _refused(root: Path, field: str, text: str) -> None:
    with pytest.raises(DatasetError) as refused:
        load_dataset(root)
    assert text in str(refused.value)
    assert refused.value.field == field, str(refused.value)


def test_the_clean_set_loads_and_has_both_labels(clean: Path) -> None:
    dataset = load_dataset(clean)
    assert {bool(e["fell"]) for e in dataset.episodes} == {True, False}


def test_an_absurd_finite_value_is_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)
    _rewrite_shard(root, _set_vector("v", 5, 10, 1e300))
    _refused(root, "v", "shard-00000.parquet: column v holds 1e+300, past any physical value")


def test_a_joint_far_past_its_limit_is_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)
    _rewrite_shard(root, _set_vector("q", 5, 12, 25.0))
    _refused(root, "q", "implausible q")


def test_a_column_of_another_dtype_is_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)

    def as_int(table: pa.Table) -> pa.Table:
        k = table.column_names.index("com_height_m")
        return table.set_column(k, "com_height_m", pa.array(np.zeros(len(table), dtype=np.int64)))

    _rewrite_shard(root, as_int)
    _refused(root, "com_height_m", "info.json says float64")  # named before the shards are joined


def test_a_shard_listed_twice_is_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)
    info = json.loads((root / "meta" / "info.json").read_text())
    info["shards"].append(info["shards"][0])
    (root / "meta" / "info.json").write_text(json.dumps(info))
    _refused(root, "shards", "listed twice")


@pytest.mark.parametrize(
    ("edit", "field", "text"),
    [
        (lambda info: info.update(episodes=info["episodes"] + 1), "episodes", "the shards hold"),
        (lambda info: info["counts"].update(abrupt=info["counts"]["abrupt"] + 1), "counts", "the shards hold"),
        (lambda info: info.update(state="bogus"), "state", "got 'bogus'"),
        (lambda info: info.update(domain="bogus"), "domain", "got 'bogus'"),
        (lambda info: info["shard_sha256"].pop("shard-00000.parquet"), "shard_sha256", "shard-00000.parquet"),
        (lambda info: info["features"]["q"].pop("shape"), "features", "features.q.shape"),
        (lambda info: info["features"]["q"].update(shape="39"), "features", "features.q.shape"),
        (lambda info: info.update(format_version=2.1), "format_version", "must be a string"),
    ],
)
def test_an_info_that_disagrees_with_its_shards_is_refused(clean: Path, tmp_path: Path, edit, field, text) -> None:  # type: ignore[no-untyped-def]
    root = _copy(clean, tmp_path)
    info = json.loads((root / "meta" / "info.json").read_text())
    edit(info)
    (root / "meta" / "info.json").write_text(json.dumps(info))
    _refused(root, field, text)


def test_a_shard_dropped_from_the_list_is_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)
    info = json.loads((root / "meta" / "info.json").read_text())
    assert len(info["shards"]) > 1
    dropped = info["shards"].pop()
    info["shard_sha256"].pop(dropped)  # edited with care: only the episode count tells
    (root / "meta" / "info.json").write_text(json.dumps(info))
    _refused(root, "episodes", "the shards hold")


def test_a_sample_rate_that_is_not_the_recorded_one_is_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)
    info = json.loads((root / "meta" / "info.json").read_text())
    info["fps"] = 50.0
    info["protocol"]["sample_rate_hz"] = 50.0  # so that the spacing, not the protocol's rate, refuses it
    (root / "meta" / "info.json").write_text(json.dumps(info))
    _refused(root, "fps", "info.json says 50 Hz")


def test_labels_that_contradict_the_recorded_com_are_refused(clean: Path, tmp_path: Path) -> None:
    dataset = load_dataset(clean)
    first_shard = [e for e in dataset.episodes if e["episode_index"] in (0, 1)]
    root = _copy(clean, tmp_path)
    flipped = first_shard[0]["episode_index"]

    def flip(episodes: list[dict[str, object]]) -> list[dict[str, object]]:
        for e in episodes:
            if e["episode_index"] == flipped:
                e["fell"] = not e["fell"]
                e["fall_time_s"] = 3.0 if e["fell"] else None
        return episodes

    _rewrite_shard(root, lambda t: t, flip)
    _refused(root, "fell", "labelled")


def test_a_fall_time_off_the_recorded_fall_is_refused(clean: Path, tmp_path: Path) -> None:
    dataset = load_dataset(clean)
    fallen = [e for e in dataset.episodes if e["fell"]]
    root = _copy(clean, tmp_path)

    def shift(episodes: list[dict[str, object]]) -> list[dict[str, object]]:
        for e in episodes:
            if e["episode_index"] == fallen[0]["episode_index"]:
                e["fall_time_s"] = float(e["fall_time_s"]) - 0.5  # type: ignore[arg-type]
        return episodes

    _rewrite_shard(root, lambda t: t, shift, shard=int(fallen[0]["episode_index"]) // 2)  # type: ignore[call-overload]
    _refused(root, "fall_time_s", "by its label")


def test_info_json_that_is_not_json_is_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)
    (root / "meta" / "info.json").write_text("{not json")
    _refused(root, "info", "not valid JSON")


def test_evaluate_refuses_data_at_another_rate_than_the_models(clean: Path) -> None:
    model = load_predictor(pretrained_dir("talos"))
    model.sample_rate_hz = 50.0
    with pytest.raises(DatasetError) as refused:
        evaluate(model, [("clean", load_dataset(clean))])
    assert refused.value.field == "fps"


def test_a_model_with_non_finite_weights_is_never_saved(tmp_path: Path) -> None:
    model = load_predictor(pretrained_dir("talos"))
    model.classifier = {**model.classifier, "fc2.bias": np.array([np.nan], dtype=np.float32)}
    with pytest.raises(PredictorFileError) as refused:
        save_predictor(model, tmp_path / "model")
    assert refused.value.field == "classifier/fc2.bias"
    assert not (tmp_path / "model").exists()


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    offset=st.floats(0.0, 1.0, exclude_max=True),
    how=st.sampled_from(("flip", "truncate", "append")),
    shard=st.integers(0, 1),
)
def test_any_corrupted_shard_is_refused_whole(clean: Path, scratch: Path, offset: float, how: str, shard: int) -> None:
    path = scratch / "data" / f"shard-{shard:05d}.parquet"
    original = (clean / "data" / path.name).read_bytes()
    k = int(offset * len(original))
    corrupted = {
        "flip": original[:k] + bytes([original[k] ^ 0x01]) + original[k + 1 :],  # one bit
        "truncate": original[:k],
        "append": original + b"\x00",
    }[how]
    path.write_bytes(corrupted)
    try:
        with pytest.raises(DatasetError) as refused:
            load_dataset(scratch)
        assert refused.value.field == path.name
    finally:
        path.write_bytes(original)


@pytest.fixture(scope="module")
def scratch(clean: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("scratch") / "set"
    shutil.copytree(clean, out)
    return out


# --- the checks one by one, on the clean set's parts (each rule killed by the mutant that drops it)


def _parts(clean: Path) -> tuple[dict[str, object], list[dict[str, object]], pa.Table]:
    import copy

    dataset = load_dataset(clean)
    return copy.deepcopy(dataset.info), copy.deepcopy(dataset.episodes), dataset.table


def _check_refuses(
    info: dict[str, object], episodes: list[dict[str, object]], table: pa.Table, field: str, whole: bool = True
) -> str:
    from safety_monitor.data.dataset_checks import DatasetCheckError, check_dataset

    with pytest.raises(DatasetCheckError) as refused:
        check_dataset(info, episodes, table, "set", whole)
    assert refused.value.field == field, str(refused.value)
    return str(refused.value)


def _fallen(episodes: list[dict[str, object]]) -> dict[str, object]:
    return next(e for e in episodes if e["fell"])


def test_a_fall_labelled_safe_is_refused(clean: Path) -> None:
    """The other way round from the flip above: a set that teaches the classifier a fall is safe."""
    info, episodes, table = _parts(clean)
    fallen = _fallen(episodes)
    fallen["fell"], fallen["fall_time_s"] = False, None
    assert "labelled 'did not fall'" in _check_refuses(info, episodes, table, "fell")


@pytest.mark.parametrize("change", [+0.5, None, "3.0"])
def test_a_fall_time_after_the_recorded_fall_or_not_a_number_is_refused(clean: Path, change: object) -> None:
    """0.5 s late (only early ones were tested), or no time at all for a fall (a TypeError before
    the check named the field)."""
    info, episodes, table = _parts(clean)
    fallen = _fallen(episodes)
    fallen["fall_time_s"] = float(fallen["fall_time_s"]) + change if isinstance(change, float) else change  # type: ignore[arg-type]
    _check_refuses(info, episodes, table, "fall_time_s")


def test_an_episode_without_rows_is_refused_by_name(clean: Path) -> None:
    info, episodes, table = _parts(clean)
    episodes.append({**episodes[0], "episode_index": 99})
    assert "episode 99 has no rows" in _check_refuses(info, episodes, table, "episode_index", whole=False)


@pytest.mark.parametrize("fps", [0, True, -40.0, 2000.0, "40", 20.0, 80.0])
def test_a_sample_rate_that_is_no_rate_or_not_the_recorded_one_is_refused(clean: Path, fps: object) -> None:
    """0 divided by zero; true read as 1 Hz; 20 and 80 Hz on a 40 Hz set (samples twice or half as
    far apart as said: the spacing is checked both ways)."""
    info, episodes, table = _parts(clean)
    info["fps"] = fps
    _check_refuses(info, episodes, table, "fps")


def test_a_v_of_another_width_is_refused(clean: Path) -> None:
    info, episodes, table = _parts(clean)
    col = table.column("v").combine_chunks()
    values = col.flatten().to_numpy().reshape(len(col), col.type.list_size)[:, :-1].copy()
    narrow = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), values.shape[1])
    table = table.set_column(table.column_names.index("v"), "v", narrow)
    _check_refuses(info, episodes, table, "q")


@pytest.mark.parametrize("shards", [[1], "shard-00000.parquet", None])
def test_a_shard_list_of_no_names_is_refused(shards: object) -> None:
    from safety_monitor.data.dataset_checks import DatasetCheckError, check_shard_list

    with pytest.raises(DatasetCheckError) as refused:
        check_shard_list(shards, "set")
    assert refused.value.field == "shards"


def test_labels_are_checked_against_the_simulators_com_on_an_estimated_set(clean: Path) -> None:
    """An estimated set records the estimate in ``com`` and the truth in ``true_com``: the labels
    come from the simulator, so a drifting estimate must not refuse a true label, and a true CoM
    that contradicts the label must."""
    info, episodes, table = _parts(clean)
    com = table.column("com").combine_chunks()
    values = com.flatten().to_numpy().reshape(len(com), 3).copy()
    true_com = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel().copy()), 3)  # pa.array may share memory
    values[:, 2] = 2.0  # the estimate's CoM far above every fall level
    table = table.set_column(
        table.column_names.index("com"), "com", pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), 3)
    )
    table = table.append_column("true_com", true_com)
    from safety_monitor.data.dataset_checks import check_dataset

    check_dataset(info, episodes, table, "set")  # labels agree with true_com
    fallen = _fallen(episodes)
    fallen["fell"], fallen["fall_time_s"] = False, None
    _check_refuses(info, episodes, table, "fell")


# --- the episode metadata that labels, windows and tables read (a NaN fall time made a fall a miss)


def _safe(episodes: list[dict[str, object]]) -> dict[str, object]:
    return next(e for e in episodes if not e["fell"])


@pytest.mark.parametrize(
    ("which", "field", "value"),
    [
        ("fallen", "fall_time_s", float("nan")),  # FNR 0.5 on a two-fall set, silently
        ("fallen", "fault_time_s", float("nan")),  # every window of the fall dropped
        ("safe", "fault_time_s", -100.0),  # windows from before the warm-up push labelled as after the fault
        ("safe", "fault_time_s", "abc"),
        ("safe", "fault_time_s", KeyError),
        ("fallen", "recorded_fault_time_s", float("inf")),  # a response time of NaN
        ("safe", "direction_deg", float("nan")),  # evaluate's sector table: ValueError
        ("safe", "direction_deg", KeyError),
        ("safe", "body", 3),
        ("safe", "fell", "false"),  # read as True
        ("safe", "fault_type", "push"),
        ("safe", "fall_time_s", 2.0),  # a fall time on a safe episode
        ("safe", "fault_times_s", [0.1]),  # not the onset
    ],
)
def test_episode_metadata_that_is_missing_not_finite_or_out_of_the_episode_is_refused(
    clean: Path, which: str, field: str, value: object
) -> None:
    info, episodes, table = _parts(clean)
    episode = _fallen(episodes) if which == "fallen" else _safe(episodes)
    if value is KeyError:
        del episode[field]
    else:
        episode[field] = value
    assert field in _check_refuses(info, episodes, table, field)


def _rewrite_metadata(root: Path, raw: bytes) -> None:
    _rewrite_shard(root, lambda table: table)
    path = root / "data" / "shard-00000.parquet"
    table = pq.read_table(path)
    pq.write_table(table.replace_schema_metadata({EPISODES_KEY: raw}), path)
    info = json.loads((root / "meta" / "info.json").read_text())
    info["shard_sha256"][path.name] = file_sha256(path)
    (root / "meta" / "info.json").write_text(json.dumps(info))


@pytest.mark.parametrize(
    ("raw", "field", "text"),
    [
        (b'[{"episode_index": 0', "shard-00000.parquet", "not valid JSON"),  # JSONDecodeError
        (b'{"episode_index": 0}', "shard-00000.parquet", "a list of objects"),  # TypeError
        (b"[0, 1]", "shard-00000.parquet", "a list of objects"),
        (b'[{"fell": false}]', "episode_index", "must be an integer"),  # KeyError
        (b'[{"episode_index": "0"}, {"episode_index": 1}]', "episode_index", "must be an integer"),
    ],
)
def test_a_shards_episode_metadata_that_is_no_list_of_indexed_objects_is_refused(
    clean: Path, tmp_path: Path, raw: bytes, field: str, text: str
) -> None:
    """Raw exceptions before; "1" and 1 were also two episodes to the duplicate check, one to
    the reader."""
    root = _copy(clean, tmp_path)
    _rewrite_metadata(root, raw)
    _refused(root, field, text)


def test_a_missing_episode_index_in_a_row_is_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)

    def null_index(table: pa.Table) -> pa.Table:
        index = table.column("episode_index").to_pylist()
        index[3] = None
        column = table.column_names.index("episode_index")
        return table.set_column(column, "episode_index", pa.array(index, type=pa.int64()))

    _rewrite_shard(root, null_index)
    _refused(root, "shard-00000.parquet", "missing values")


def test_an_episodes_rows_split_in_two_runs_are_refused(clean: Path, tmp_path: Path) -> None:
    """Each run passed the time check alone; the reader merged them into one episode whose time
    went backwards."""
    root = _copy(clean, tmp_path)

    def split(table: pa.Table) -> pa.Table:
        index = table.column("episode_index").to_numpy()
        first = np.flatnonzero(index == index[0])
        rest = np.flatnonzero(index != index[0])
        half = len(first) // 2
        return table.take(np.concatenate([first[:half], rest, first[half:]]))

    _rewrite_shard(root, split)
    _refused(root, "shard-00000.parquet", "not together")


def test_a_truncated_episode_is_refused_by_its_frame_count(clean: Path, tmp_path: Path) -> None:
    """Its last rows cut: a fall's end, or a safe episode's fault, gone, and still a safe episode."""
    root = _copy(clean, tmp_path)

    def truncate(table: pa.Table) -> pa.Table:
        index = table.column("episode_index").to_numpy()
        keep = np.ones(len(index), dtype=bool)
        keep[np.flatnonzero(index == index[0])[-20:]] = False
        return table.filter(pa.array(keep))

    _rewrite_shard(root, truncate)
    _refused(root, "frames", "its metadata says")


@pytest.mark.parametrize("edit", ["empty", "drop q", "time_s as a list"])
def test_features_in_info_json_are_checked_against_the_librarys_columns(clean: Path, tmp_path: Path, edit: str) -> None:
    """features {} switched off every column check (a missing q then a KeyError in the load)."""
    root = _copy(clean, tmp_path)
    info = json.loads((root / "meta" / "info.json").read_text())
    if edit == "empty":
        info["features"] = {}
    elif edit == "drop q":
        del info["features"]["q"]
    else:
        info["features"]["time_s"] = {"dtype": "float64", "shape": [2]}
    (root / "meta" / "info.json").write_text(json.dumps(info))
    _refused(root, "features", "this library's talos sets have")


@pytest.mark.parametrize(
    ("state", "rate_hz", "fits"),
    [
        ("true", 40.0, True),
        ("true", 150.0, False),
        ("true", 1000.0, True),
        ("estimated", 40.0, True),
        ("estimated", 60.0, False),
        ("estimated", 1000.0, False),
        ("estimated", 250.0, True),
    ],
)
def test_a_sample_rate_the_recorder_cannot_keep_is_refused_before_generation(
    tmp_path: Path, state: str, rate_hz: float, fits: bool
) -> None:
    """The loader allows 10 % spacing jitter; samples on 1 ms plant steps (true state) or 2 ms
    control ticks (estimate) at 150 Hz come 6 and 7 ms apart: a set generated and then refused."""
    from robots.errors import InvalidConfigError

    def request() -> GenerationRequest:
        overrides = {"sample_rate_hz": rate_hz}
        return GenerationRequest("talos", {"abrupt": 1}, tmp_path / "set", state=state, protocol_overrides=overrides)

    if fits:
        request()
    else:
        with pytest.raises(InvalidConfigError) as refused:
            request()
        assert refused.value.field == "sample_rate_hz"


def test_an_episode_list_that_disagrees_with_the_shards_is_refused(clean: Path, tmp_path: Path) -> None:
    """meta/episodes.jsonl, what a pandas user reads, was never compared with the shards."""
    root = _copy(clean, tmp_path)
    path = root / "meta" / "episodes.jsonl"
    lines = path.read_text().splitlines()
    first = json.loads(lines[0])
    first["fell"] = not first["fell"]
    path.write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    _refused(root, "episodes.jsonl", "disagrees with the shards' episode metadata at its entry 0")
    path.write_text("\n".join(lines[1:]) + "\n")  # an episode left out
    _refused(root, "episodes.jsonl", "disagrees")
    path.unlink()  # none at all: the shards' metadata is the record
    assert len(load_dataset(root).episodes) == len(lines)


def test_an_episode_of_another_domain_or_state_than_the_sets_is_refused(clean: Path) -> None:
    for key, value in (("domain", "hardware-like"), ("state", "estimated")):
        info, episodes, table = _parts(clean)
        episodes[1][key] = value
        assert f"has {key} {value!r}" in _check_refuses(info, episodes, table, key)


def test_an_episode_the_set_does_not_hold_is_refused(clean: Path) -> None:
    dataset = load_dataset(clean)
    assert len(dataset.episode(dataset.episodes[0]["episode_index"])["time_s"]) > 0  # type: ignore[arg-type]
    with pytest.raises(DatasetError) as refused:
        dataset.episode(999)  # empty arrays before
    assert refused.value.field == "episode_index"


@pytest.mark.parametrize("protocol_too", [False, True])
@pytest.mark.parametrize("fps", [43.0, 37.0])
def test_a_sample_rate_a_few_percent_off_is_refused(clean: Path, fps: float, protocol_too: bool) -> None:
    """43 or 37 Hz on a 40 Hz set passed the per-sample 10 % tolerance (meant for the ticks'
    jitter), and a model trained on it sampled at that rate: refused against the protocol's rate,
    and, with that edited too, by the mean spacing."""
    info, episodes, table = _parts(clean)
    info["fps"] = fps
    if protocol_too:
        info["protocol"] = {**info["protocol"], "sample_rate_hz": fps}  # type: ignore[dict-item]
    text = _check_refuses(info, episodes, table, "fps")
    assert ("on average" in text) if protocol_too else ("not the protocol's sample_rate_hz" in text)


def test_a_fall_time_after_the_recording_is_refused_when_the_com_stays_in_the_fall_band(clean: Path) -> None:
    """A fall whose recorded CoM never goes 5 cm under the fall level (2 of 11 falls of a small
    set) had no upper bound on its fall time: 5 s after its last sample loaded, its windows
    labelled 5-6 s to go."""
    from robots import load_spec
    from safety_monitor.data.dataset_checks import FALL_LEVEL_MARGIN_M, check_dataset

    info, episodes, table = _parts(clean)
    fallen = _fallen(episodes)
    level = load_spec(str(info["robot"])).fall_height_m
    index = table.column("episode_index").to_numpy()
    com = table.column("com").combine_chunks()
    values = com.flatten().to_numpy().reshape(len(com), 3).copy()
    rows = index == fallen["episode_index"]
    values[rows, 2] = np.maximum(values[rows, 2], level - FALL_LEVEL_MARGIN_M + 0.002)  # inside the band
    table = table.set_column(
        table.column_names.index("com"), "com", pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), 3)
    )
    check_dataset(info, episodes, table, "set")  # the true label still agrees
    fallen["fall_time_s"] = float(table.column("time_s").to_numpy()[rows][-1]) + 5.0
    assert "fell at" in _check_refuses(info, episodes, table, "fall_time_s")


def _add_column(name: str, array: Callable[[pa.Table], pa.Array]) -> Callable[[pa.Table], pa.Table]:
    return lambda table: table.append_column(name, array(table))


def _as_list(name: str, size: int) -> Callable[[pa.Table], pa.Table]:
    def change(table: pa.Table) -> pa.Table:
        values = np.repeat(table.column(name).to_numpy()[:, None], size, axis=1)
        array = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), size)
        return table.set_column(table.column_names.index(name), name, array)

    return change


@pytest.mark.parametrize(
    ("change", "field", "text"),
    [
        (_add_column("bogus", lambda t: pa.array(np.zeros(len(t)))), "bogus", "does not declare: ['bogus']"),
        (_as_list("com_height_m", 3), "com_height_m", "expected a scalar float64"),  # loaded as (rows, 3)
        (_as_list("com_x_m", 1), "com_x_m", "expected a scalar float64"),  # an object-dtype feature matrix
        (
            lambda t: t.set_column(1, "frame_index", pa.array(np.zeros(len(t), dtype=np.int64))),
            "frame_index",
            "frame_index 0 at row 1, expected 1",
        ),
    ],
)
def test_columns_off_the_schema_are_refused(
    clean: Path, tmp_path: Path, change: Callable[[pa.Table], pa.Table], field: str, text: str
) -> None:
    root = _copy(clean, tmp_path)
    _rewrite_shard(root, change)
    _refused(root, field, text)


def _edit_episodes(root: Path, edit: Callable[[dict[str, object]], None]) -> None:
    """Every record of the episodes edited alike (the shards' and episodes.jsonl), checksums anew."""
    for shard in (0, 1):

        def each(episodes: list[dict[str, object]]) -> list[dict[str, object]]:
            for e in episodes:
                edit(e)
            return episodes

        _rewrite_shard(root, lambda t: t, each, shard)
    path = root / "meta" / "episodes.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    for e in rows:
        edit(e)
    path.write_text("".join(json.dumps(e) + "\n" for e in rows))


def _edit_info(root: Path, edit: Callable[[dict[str, object]], None]) -> None:
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    edit(info)
    path.write_text(json.dumps(info))


@pytest.mark.parametrize(
    ("episodes", "info", "field", "text"),
    [
        (lambda e: e.update(robot="g1"), None, "robot", "has robot 'g1', info.json 'talos'"),
        (lambda e: e.update(directions="sagittal"), None, "directions", "has directions 'sagittal'"),
        (lambda e: e.update(seed=int(e["seed"]) + 1), None, "seed", "the set's seed 3 draws"),  # type: ignore[call-overload]
        (None, lambda i: i.update(seed=4), "seed", "the set's seed 4 draws"),  # no longer reproduces them
        (None, lambda i: i["protocol"].update(robot="g1"), "robot", "protocol.robot 'g1'"),
        (None, lambda i: i.update(directions="sagittal"), "directions", "protocol.directions 'omni'"),
    ],
)
def test_episodes_and_info_that_contradict_each_other_are_refused(
    clean: Path,
    tmp_path: Path,
    episodes: Callable[[dict[str, object]], None] | None,
    info: Callable[[dict[str, object]], None] | None,
    field: str,
    text: str,
) -> None:
    root = _copy(clean, tmp_path)
    if episodes is not None:
        _edit_episodes(root, episodes)
    if info is not None:
        _edit_info(root, info)
    _refused(root, field, text)


def test_episodes_numbered_other_than_in_order_are_refused(clean: Path, tmp_path: Path) -> None:
    root = _copy(clean, tmp_path)

    def renumber(table: pa.Table) -> pa.Table:
        index = table.column("episode_index").to_numpy().copy()
        index[index == 3] = 7
        return table.set_column(0, "episode_index", pa.array(index))

    def seven(e: dict[str, object]) -> None:
        if e["episode_index"] == 3:
            e["episode_index"] = 7

    _rewrite_shard(root, renumber, lambda episodes: [seven(e) or e for e in episodes], 1)  # type: ignore[func-returns-value]
    path = root / "meta" / "episodes.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    for e in rows:
        seven(e)
    path.write_text("".join(json.dumps(e) + "\n" for e in rows))
    _refused(root, "episode_index", "episode 7 stands at place 3")


def test_the_last_episodes_fault_type_and_a_negative_seed_are_checked(clean: Path) -> None:
    info, episodes, table = _parts(clean)
    episodes[-1]["fault_type"] = "abrupt"  # the counts put an incipient one last
    assert "fault_type" in _check_refuses(info, episodes, table, "fault_type")
    info, episodes, table = _parts(clean)
    info["seed"] = -1
    _check_refuses(info, episodes, table, "seed")


@pytest.mark.parametrize("late", [False, True])
def test_a_fall_time_just_past_its_slack_is_refused(clean: Path, late: bool) -> None:
    """One sample period and 10 ms of slack (35 ms at 40 Hz) each side: 40 ms off is refused (the
    tests shifted by 0.5 s, and twice the slack passed them)."""
    from safety_monitor.data.dataset_checks import FALL_LEVEL_MARGIN_M, column_array

    info, episodes, table = _parts(clean)
    fallen = _fallen(episodes)
    rows = column_array(table, "episode_index") == fallen["episode_index"]
    height, times = column_array(table, "com")[rows, 2], column_array(table, "time_s")[rows]
    level = load_spec("talos").fall_height_m
    if late:
        below = np.nonzero(height < level - FALL_LEVEL_MARGIN_M)[0]
        fallen["fall_time_s"] = float(times[below[0]]) + 0.04
    else:
        fallen["fall_time_s"] = float(times[np.nonzero(height < level + FALL_LEVEL_MARGIN_M)[0][0]]) - 0.04
    _check_refuses(info, episodes, table, "fall_time_s")


def test_a_rate_of_1000_hz_is_a_rate_and_the_onset_may_sit_up_to_a_period_before_the_samples(clean: Path) -> None:
    """fps 1000 is inside (0, 1000] (refused here for its samples' spacing, not as no rate); an
    onset half a period before the first sample is one the recording's grid missed (taken),
    half a period after the last is past the recording (refused)."""
    from safety_monitor.data.dataset_checks import check_dataset, column_array

    info, episodes, table = _parts(clean)
    info["fps"] = 1000
    info["protocol"]["sample_rate_hz"] = 1000  # type: ignore[index]
    assert "apart" in _check_refuses(info, episodes, table, "fps")
    info, episodes, table = _parts(clean)
    e = _safe(episodes)
    times = column_array(table, "time_s")[column_array(table, "episode_index") == e["episode_index"]]
    period = 1.0 / float(info["fps"])  # type: ignore[arg-type]
    early = float(times[0]) - period / 2
    e.update(fault_time_s=early, recorded_fault_time_s=early, fault_times_s=[early])
    check_dataset(info, episodes, table, "set")
    late = float(times[-1]) + period / 2
    e.update(fault_time_s=late, recorded_fault_time_s=late, fault_times_s=[late])
    _check_refuses(info, episodes, table, "fault_time_s")


def _with_column(table: pa.Table, name: str, values: np.ndarray) -> pa.Table:
    if values.ndim == 1:
        array = pa.array(values)
    else:
        array = pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), values.shape[1])
    return table.set_column(table.column_names.index(name), name, array)


def _on_the_grid(clean: Path) -> tuple[dict[str, object], list[dict[str, object]], pa.Table, np.ndarray, float]:
    """The clean set with its samples moved onto the exact 1/fps grid (under 2 ms each): the
    tolerances below are then measured from no jitter."""
    from safety_monitor.data.dataset_checks import column_array

    info, episodes, table = _parts(clean)
    index, time_s = column_array(table, "episode_index"), column_array(table, "time_s").copy()
    period = 1.0 / float(info["fps"])  # type: ignore[arg-type]
    for number in np.unique(index):
        rows = np.nonzero(index == number)[0]
        time_s[rows] = time_s[rows[0]] + period * np.arange(len(rows))
    table = _with_column(table, "time_s", time_s)
    from safety_monitor.data.dataset_checks import check_dataset

    check_dataset(info, episodes, table, "set")
    return info, episodes, table, time_s, period


def _judged(  # type: ignore[no-untyped-def]
    info, episodes, table, refused: bool, field: str, text: str = ""
) -> None:
    """Refused naming ``field`` (with ``text`` in the message), or taken whole."""
    from safety_monitor.data.dataset_checks import check_dataset

    if refused:
        assert text in _check_refuses(info, episodes, table, field)
    else:
        check_dataset(info, episodes, table, "set")


@pytest.mark.parametrize(("shift", "refused"), [(0.08, False), (0.12, True)])
def test_a_sample_off_the_grid_by_the_ticks_jitter_is_taken_and_past_ten_percent_refused(
    clean: Path, shift: float, refused: bool
) -> None:
    """The per-sample tolerance is 10 % of the period (the control tick's jitter at 40 Hz is 4 %):
    one sample 8 % of a period late passes, 12 % is refused."""

    info, episodes, table, time_s, period = _on_the_grid(clean)
    time_s[5] += shift * period
    _judged(info, episodes, _with_column(table, "time_s", time_s), refused, "fps", "apart, info.json says")


@pytest.mark.parametrize(("stretch", "refused"), [(0.008, False), (0.015, True)])
def test_a_mean_sample_step_within_one_percent_of_the_period_is_taken_and_past_it_refused(
    clean: Path, stretch: float, refused: bool
) -> None:
    """Every step of every episode 0.8 % long passes; 1.5 % long (each step well inside the 10 %
    per-sample tolerance) is refused on the mean."""
    from safety_monitor.data.dataset_checks import column_array

    info, episodes, table, time_s, period = _on_the_grid(clean)
    index = column_array(table, "episode_index")
    for number in np.unique(index):
        rows = np.nonzero(index == number)[0]
        time_s[rows] = time_s[rows[0]] + (1 + stretch) * period * np.arange(len(rows))
    _judged(info, episodes, _with_column(table, "time_s", time_s), refused, "fps", "on average")


@pytest.mark.parametrize(("offset_m", "refused"), [(0.04, False), (0.06, True)])
@pytest.mark.parametrize("fell", [True, False])
def test_a_label_is_checked_against_the_fall_level_with_a_five_centimetre_margin(
    clean: Path, fell: bool, offset_m: float, refused: bool
) -> None:
    """A fall whose CoM stays 4 cm over the level (the nominal model's CoM, read against the
    plant's fall) is taken, 6 cm over is refused; a safe episode dipping 4 cm under it is taken,
    6 cm under is refused."""
    from safety_monitor.data.dataset_checks import column_array

    info, episodes, table = _parts(clean)
    level = load_spec(str(info["robot"])).fall_height_m
    e = _fallen(episodes) if fell else _safe(episodes)
    rows = column_array(table, "episode_index") == e["episode_index"]
    com = column_array(table, "com").copy()
    if fell:
        com[rows, 2] = np.maximum(com[rows, 2], level + offset_m)
    else:
        com[np.nonzero(rows)[0][-1], 2] = level - offset_m
    _judged(info, episodes, _with_column(table, "com", com), refused, "fell")

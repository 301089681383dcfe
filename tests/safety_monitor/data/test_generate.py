"""Dataset generation: determinism across executors, resumption, validation on load."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from robots import InvalidConfigError, UnknownRobotError
from safety_monitor.data.dataset import DatasetError, load_dataset
from safety_monitor.data.episode import simulate_episode
from safety_monitor.data.generate import GenerationRequest, generate, parse_counts
from safety_monitor.data.schema import INDEX_COLUMNS, SCALAR_COLUMNS, vector_columns

# Short episodes: the fault soon after the warm-up, 0.5 s of settling.
FAST = {"fault_delay_s": (0.3, 0.5), "settle_s": 0.5, "warmup_time_s": 0.1}
COUNTS = {"abrupt": 2, "incipient": 1, "intermittent": 1}


def _request(out: Path, **kwargs: object) -> GenerationRequest:
    args: dict[str, object] = {"robot": "talos", "counts": COUNTS, "out": out, "seed": 11, "shard_size": 2}
    args.update(kwargs)
    args.setdefault("protocol_overrides", FAST)
    return GenerationRequest(**args)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    generate(_request(out), workers=1, progress=False)
    return out


def _frames(root: Path) -> dict[str, np.ndarray]:
    table = load_dataset(root).table
    return {
        name: np.asarray(
            table.column(name).combine_chunks().flatten()
            if "list" in str(table.column(name).type)
            else table.column(name)
        )
        for name in table.column_names
    }


def _assert_same(a: Path, b: Path) -> None:
    fa, fb = _frames(a), _frames(b)
    assert fa.keys() == fb.keys()
    episodes = fa["episode_index"]
    differ: dict[str, object] = {}
    for name in fa:
        if fa[name].shape != fb[name].shape:
            differ[name] = "shape"
            continue
        x, y = fa[name], fb[name]
        mismatch = x != y
        if x.dtype.kind == "f":
            mismatch &= ~(np.isnan(x) & np.isnan(y))
        if mismatch.any():
            rows = np.nonzero(mismatch)[0] // (x.size // len(episodes))
            differ[name] = sorted({int(e) for e in episodes[rows]})
    assert not differ, f"columns differ (name: episodes): {differ}"
    assert load_dataset(a).episodes == load_dataset(b).episodes


def test_layout_and_schema(reference: Path) -> None:
    info = json.loads((reference / "meta" / "info.json").read_text())
    assert info["robot"] == "talos" and info["fps"] == 40.0 and info["episodes"] == 4
    assert info["features"]["q"]["shape"] == [39]
    lines = (reference / "meta" / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 4 and {json.loads(line)["fault_type"] for line in lines} == set(COUNTS)
    # Readable by plain pyarrow, without this package's loader.
    table = pq.read_table(reference / "data" / info["shards"][0])
    assert "com_x_m" in table.column_names and "episode_index" in table.column_names
    # The column order of format 2.0/2.1 files: a resumed data set's new shards must match its old
    # ones (pyarrow refuses shards whose schemas differ), whatever becomes a feature.
    scalars = table.column_names[2 : 2 + len(SCALAR_COLUMNS)]
    assert scalars[:4] == ["time_s", "com_x_m", "com_y_m", "com_z_m"]
    assert scalars[-8:] == [
        "contact_point_x_m",
        "contact_point_y_m",
        "com_height_m",
        "zmp_margin_m",
        "capture_point_margin_m",
        "applied_force_x_n",
        "applied_force_y_n",
        "applied_force_z_n",
    ]
    assert table.column_names == [*INDEX_COLUMNS, *SCALAR_COLUMNS, *vector_columns(39, 38)]
    dataset = load_dataset(reference)
    for meta in dataset.episodes:
        episode = dataset.episode(int(meta["episode_index"]))  # type: ignore[call-overload]
        np.testing.assert_allclose(np.diff(episode["time_s"]), 0.025, atol=1e-9)
        assert episode["q"].shape[1] == 39
        assert meta["frames"] == len(episode["time_s"])


def test_same_output_with_two_workers(reference: Path, tmp_path: Path) -> None:
    generate(_request(tmp_path), workers=2, progress=False)
    _assert_same(reference, tmp_path)


def test_same_output_on_ray(reference: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    generate(_request(tmp_path), workers=2, executor="ray", progress=False)
    _assert_same(reference, tmp_path)


def test_an_episode_does_not_depend_on_the_process_random_state(tmp_path: Path) -> None:
    """The C library's and NumPy's global generators (which a worker's earlier work advances)
    leave a trajectory untouched, to the last bit."""
    import pinocchio as pin

    request = _request(tmp_path)
    episode, protocol = request.episodes()[0], request.protocol()
    runs = []
    for seed in (0, 41):
        pin.seed(seed)
        np.random.seed(seed)
        runs.append(simulate_episode(request.robot, protocol, episode).columns)
    assert runs[0].keys() == runs[1].keys()
    assert [k for k in runs[0] if not np.array_equal(runs[0][k], runs[1][k], equal_nan=True)] == []


def test_resumes_after_an_interrupted_run(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "resumed"
    shutil.copytree(reference, out)
    # An interrupted run: one shard never renamed into place, its temp file left behind.
    (out / "data" / "shard-00001.parquet").rename(out / "data" / ".shard-00001.parquet.tmp-999")
    (out / "meta" / "info.json").unlink()
    kept = (out / "data" / "shard-00000.parquet").stat().st_mtime_ns
    summary = generate(_request(out), workers=1, progress=False)
    assert summary.shards_simulated == 1 and summary.shards_skipped == 1
    assert (out / "data" / "shard-00000.parquet").stat().st_mtime_ns == kept
    assert not list((out / "data").glob(".shard-*"))
    _assert_same(reference, out)


def test_corrupt_shard_is_reported_by_name(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "corrupt"
    shutil.copytree(reference, out)
    shard = out / "data" / "shard-00001.parquet"
    with open(shard, "r+b") as f:
        f.truncate(os.path.getsize(shard) // 2)
    with pytest.raises(DatasetError) as err:
        load_dataset(out)
    assert "shard-00001.parquet" in str(err.value)
    (out / "data" / "shard-00000.parquet").unlink()
    with pytest.raises(DatasetError, match=r"shard-00000\.parquet"):
        load_dataset(out)


def test_another_request_into_the_same_folder_is_refused(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "other"
    shutil.copytree(reference, out)
    with pytest.raises(InvalidConfigError, match="seed differ") as err:
        generate(_request(out, seed=12), workers=1, progress=False)
    assert err.value.field == "out"


def test_a_set_begun_by_another_library_version_is_not_finished_by_this_one(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "older"
    shutil.copytree(reference, out)
    (out / "meta" / "info.json").unlink()
    (out / "data" / "shard-00001.parquet").unlink()
    request = json.loads((out / "meta" / "request.json").read_text())
    request["library_version"] = "0.0.9"
    (out / "meta" / "request.json").write_text(json.dumps(request, indent=2, sort_keys=True))
    with pytest.raises(InvalidConfigError, match=r"library version 0\.0\.9") as err:
        generate(_request(out), workers=1, progress=False)
    assert err.value.field == "out"
    assert not (out / "data" / "shard-00001.parquet").exists()


@pytest.mark.parametrize(
    ("edit", "refusal"),
    [
        ({"simulation_sha256": "0" * 64}, r"begun by other simulation code \(its sources' sha256 000000000000"),
        ({"simulation_sha256": None}, r"other simulation code \(its sources' sha256 not recorded"),
        ({"dependencies": {"mujoco": "3.0.0"}}, r"begun on other libraries \(mujoco 3\.0\.0 -> "),
    ],
)
def test_a_set_begun_by_other_simulation_code_or_libraries_is_not_finished(
    reference: Path, tmp_path: Path, edit: dict[str, object], refusal: str
) -> None:
    """The library version stayed 0.1.0 through every change of the physics: a set begun by one
    checkout was finished by another, its shards from two simulators. The request records the
    simulation sources' digest and the libraries' versions, and a resume needs the same."""
    out = tmp_path / "other-code"
    shutil.copytree(reference, out)
    (out / "meta" / "info.json").unlink()
    (out / "data" / "shard-00001.parquet").unlink()
    request = json.loads((out / "meta" / "request.json").read_text())
    assert len(request["simulation_sha256"]) == 64 and "mujoco" in request["dependencies"]
    for key, value in edit.items():
        if isinstance(value, dict):
            request[key] = {**request[key], **value}
        elif value is None:
            del request[key]
        else:
            request[key] = value
    (out / "meta" / "request.json").write_text(json.dumps(request, indent=2, sort_keys=True))
    with pytest.raises(InvalidConfigError, match=refusal) as err:
        generate(_request(out), workers=1, progress=False)
    assert err.value.field == "out"
    assert not (out / "data" / "shard-00001.parquet").exists()


def test_a_second_generate_into_a_folder_being_written_is_refused(reference: Path, tmp_path: Path) -> None:
    """Two runs on one --out interleaved (two seeds' shards under one request; one run's sweep
    deleted the other's shard being written). The run holds an exclusive lock on the folder."""
    import fcntl

    out = tmp_path / "busy"
    shutil.copytree(reference, out)
    before = {p.name: p.read_bytes() for p in (out / "data").iterdir()}
    with open(out / "meta" / "generate.lock", "a+") as held:
        fcntl.flock(held.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running generate holds it
        held.truncate(0)
        held.write("pid 4242")
        held.flush()
        with pytest.raises(InvalidConfigError, match=r"being written by another generate \(pid 4242\)") as err:
            generate(_request(out, seed=12), workers=1, progress=False)
        assert err.value.field == "out"
    assert {p.name: p.read_bytes() for p in (out / "data").iterdir()} == before
    summary = generate(_request(out), workers=1, progress=False)  # released: the same request resumes it
    assert summary.shards_skipped == 2 and summary.shards_simulated == 0


def _digest_fails_at(call: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """generate's ``call``-th shard digest raises as on a full disk."""
    from safety_monitor.data import generate as generation

    recorded: list[Path] = []
    real = generation.file_sha256

    def failing(path: Path) -> str:
        recorded.append(path)
        if len(recorded) == call:
            raise OSError(28, "No space left on device")
        return real(path)

    monkeypatch.setattr(generation, "file_sha256", failing)


def test_an_error_in_the_main_process_stops_the_workers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The second shard's digest cannot be recorded (a full disk): generate raises, and the
    worker no longer simulates every remaining shard for nobody (all six were written)."""
    _digest_fails_at(2, monkeypatch)
    out = tmp_path / "failing"
    with pytest.raises(OSError, match="No space left"):
        generate(_request(out, counts={"abrupt": 6}, shard_size=1), workers=1, progress=False)
    import multiprocessing

    assert not multiprocessing.active_children()  # the pool's processes killed, not left running
    time.sleep(2.0)  # a pool left running would write the next shards meanwhile
    written = sorted(p.name for p in (out / "data").glob("shard-*.parquet"))
    assert len(written) <= 3, written  # the two recorded, at most the one being written then


def test_a_set_past_shard_99999_is_still_its_own_folder(tmp_path: Path) -> None:
    from safety_monitor.data.dataset import shard_name
    from safety_monitor.data.generate import check_out_folder

    (tmp_path / "data").mkdir()
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta" / "request.json").write_text("{}")
    (tmp_path / "data" / shard_name(100000)).write_bytes(b"")  # six digits
    (tmp_path / "data" / f".{shard_name(123456)}.tmp-77").write_bytes(b"")
    check_out_folder(tmp_path)  # refused as a foreign file before


def test_the_simulation_digest_covers_the_simulation_packages_sources() -> None:
    from safety_monitor.data import provenance

    digest = provenance.simulation_sha256()
    assert len(digest) == 64
    for package in provenance.SIMULATION_PACKAGES:
        assert (provenance._ROOT / package / "__init__.py").is_file()  # the packages are where it reads


def test_the_request_records_the_sole_release_and_an_older_set_is_finished_without(
    reference: Path, tmp_path: Path
) -> None:
    """A set begun before the standing controller's sole release (its request records none) is
    refused naming it and the option, and finished without it when asked."""
    request = json.loads((reference / "meta" / "request.json").read_text())
    assert request["protocol"]["sole_release"] is True
    out = tmp_path / "before-release"
    shutil.copytree(reference, out)
    (out / "meta" / "info.json").unlink()
    (out / "data" / "shard-00001.parquet").unlink()
    del request["protocol"]["sole_release"]
    (out / "meta" / "request.json").write_text(json.dumps(request, indent=2, sort_keys=True))
    refusal = r"before the standing controller's sole release.*--no-sole-release"
    with pytest.raises(InvalidConfigError, match=refusal) as err:
        generate(_request(out), workers=1, progress=False)
    assert err.value.field == "out"
    assert "protocol.sole_release" in str(err.value)
    assert not (out / "data" / "shard-00001.parquet").exists()
    # Asked without it, it is finished.
    summary = generate(_request(out, protocol_overrides={**FAST, "sole_release": False}), workers=1, progress=False)
    assert summary.shards_simulated == 1
    assert json.loads((out / "meta" / "request.json").read_text())["protocol"]["sole_release"] is False
    # A seed of another request is still named by its field.
    with pytest.raises(InvalidConfigError, match=r"seed differ"):
        generate(_request(out, seed=12, protocol_overrides={**FAST, "sole_release": False}), workers=1, progress=False)


def test_a_shard_modified_after_generation_is_simulated_again_on_a_rerun(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "modified"
    shutil.copytree(reference, out)
    # A valid shard in the wrong place: it reads as a whole, plausible shard; only its digest tells.
    shutil.copyfile(out / "data" / "shard-00000.parquet", out / "data" / "shard-00001.parquet")
    with pytest.raises(DatasetError, match="shard_sha256"):
        load_dataset(out)
    summary = generate(_request(out), workers=1, progress=False)
    assert (summary.shards_replaced, summary.shards_simulated, summary.shards_skipped) == (1, 1, 1)
    assert _files(out) == _files(reference)


def test_an_interrupted_run_records_its_shards_digests(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    shutil.copytree(reference, out)
    info = json.loads((out / "meta" / "info.json").read_text())
    (out / "meta" / "info.json").unlink()  # as if interrupted: the progress record holds the digests
    (out / "meta" / "shards.json").write_text(json.dumps(info["shard_sha256"]))
    shutil.copyfile(out / "data" / "shard-00000.parquet", out / "data" / "shard-00001.parquet")
    summary = generate(_request(out), workers=1, progress=False)
    assert summary.shards_replaced == 1
    assert _files(out) == _files(reference)
    assert not (out / "meta" / "shards.json").exists()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"counts": {"abrupt": 0}}, "count"),
        ({"counts": {"sideways": 3}}, "count"),
        ({"robot": "asimo"}, "robot"),
        ({"protocol_overrides": {"abrupt_range_n": (-5.0, 10.0)}}, "abrupt_range_n"),
        ({"domain": "moon"}, "domain"),
        ({"counts": {"abrupt": 2.5}}, "count"),
        ({"counts": {"abrupt": "2"}}, "count"),
        ({"counts": {"abrupt": True}}, "count"),
        ({"seed": 1.5}, "seed"),
        ({"seed": "1"}, "seed"),
        ({"shard_size": 2.5}, "shard_size"),
        ({"protocol_overrides": {**FAST, "no_such_field": 1}}, "protocol_overrides"),
        # The request's own fields: another robot's protocol claimed the folder before a worker
        # refused it; directions raised a TypeError naming nothing.
        ({"protocol_overrides": {**FAST, "robot": "g1"}}, "protocol_overrides"),
        ({"protocol_overrides": {**FAST, "directions": "sagittal"}}, "protocol_overrides"),
        ({"protocol_overrides": {**FAST, "abrupt_range_n": "0,5"}}, "abrupt_range_n"),
        ({"protocol_overrides": {**FAST, "fault_delay_s": (0.0, float("inf"))}}, "fault_delay_s"),
        ({"protocol_overrides": {**FAST, "settle_s": float("inf")}}, "settle_s"),
        ({"protocol_overrides": {**FAST, "sample_rate_hz": float("inf")}}, "sample_rate_hz"),
        ({"protocol_overrides": {**FAST, "warmup_time_s": -1.0}}, "warmup_time_s"),
        ({"protocol_overrides": {**FAST, "abrupt_duration_s": 0.0}}, "abrupt_duration_s"),
        ({"protocol_overrides": {**FAST, "direction_deg": float("nan")}}, "direction_deg"),
        ({"protocol_overrides": {**FAST, "body": "no_such_link"}}, "body"),
    ],
)
def test_bad_requests_fail_before_any_simulation(tmp_path: Path, kwargs: dict[str, object], field: str) -> None:
    out = tmp_path / "never"
    with pytest.raises((InvalidConfigError, UnknownRobotError)) as err:
        _request(out, **kwargs)
    assert err.value.field == field
    assert not out.exists()


def test_numpy_integers_are_whole_numbers_in_a_request(tmp_path: Path) -> None:
    request = _request(tmp_path / "np", seed=np.int64(3), counts={"abrupt": np.int64(2)}, shard_size=np.int32(2))
    assert json.dumps(request.to_json())  # the request is written as JSON
    assert request.seed == 3 and type(request.seed) is int and request.counts == {"abrupt": 2}


def test_count_parsing() -> None:
    assert parse_counts("abrupt=900,incipient=900,intermittent=100") == {
        "abrupt": 900,
        "incipient": 900,
        "intermittent": 100,
    }
    with pytest.raises(InvalidConfigError, match="sideways"):
        parse_counts("sideways=3")
    with pytest.raises(InvalidConfigError, match="integer"):
        parse_counts("abrupt=many")


def test_hardware_like_episode_records_its_randomisation(tmp_path: Path) -> None:
    generate(_request(tmp_path, counts={"abrupt": 1}, domain="hardware-like"), workers=1, progress=False)
    (meta,) = load_dataset(tmp_path).episodes
    assert meta["domain"] == "hardware-like"
    assert meta["recorded_fault_time_s"] != meta["fault_time_s"]
    assert 0.85 < float(meta["domain_mass_scale_total"]) < 1.15  # type: ignore[arg-type]
    assert 0.7 <= float(meta["domain_friction"]) <= 1.2  # type: ignore[arg-type]


def test_the_hardware_like_domain_runs_on_the_estimate_and_records_the_truth(tmp_path: Path) -> None:
    request = _request(tmp_path / "a", counts={"abrupt": 1}, domain="hardware-like")
    assert request.state == "estimated"  # the domain's default
    generate(request, workers=1, progress=False)
    data = load_dataset(tmp_path / "a")
    (meta,) = data.episodes
    assert data.state == "estimated" and meta["state"] == "estimated"
    episode = data.episode(0)
    for column in ("true_q", "true_v", "true_com"):
        assert column in data.info["features"]  # type: ignore[operator]
    # The estimate is near the truth, and not the truth.
    base_velocity_error = np.abs(episode["v"][:, :3] - episode["true_v"][:, :3])
    assert 0 < base_velocity_error.mean() < 0.05
    np.testing.assert_allclose(episode["com"], episode["true_com"], atol=0.05)
    # Deterministic: the same request gives the same bytes.
    generate(_request(tmp_path / "b", counts={"abrupt": 1}, domain="hardware-like"), workers=1, progress=False)
    for name in ("shard-00000.parquet",):
        assert (tmp_path / "a" / "data" / name).read_bytes() == (tmp_path / "b" / "data" / name).read_bytes()
    true_state = _request(tmp_path / "c", counts={"abrupt": 1}, domain="hardware-like", state="true")
    assert true_state.state == "true" and "true" in json.dumps(true_state.to_json())


class _Terminal:
    """A stand-in stderr that says it is a terminal, keeping what is written."""

    def __init__(self, tty: bool) -> None:
        self.tty = tty
        self.text = ""

    def write(self, text: str) -> int:
        self.text += text
        return len(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return self.tty


@pytest.mark.parametrize(("tty", "progress", "drawn"), [(True, True, True), (True, False, False), (False, True, False)])
def test_generate_draws_a_bar_on_a_terminal_only(
    reference: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, tty: bool, progress: bool, drawn: bool
) -> None:
    """A resumed data set (every shard already there) still reports its shards: 2 of 2."""
    out = tmp_path / "resumed"
    shutil.copytree(reference, out)
    stderr = _Terminal(tty)
    monkeypatch.setattr("sys.stderr", stderr)
    summary = generate(_request(out), workers=1, progress=progress)
    assert summary.shards_skipped == 2
    assert ("generate talos" in stderr.text and "2/2" in stderr.text) is drawn
    if not drawn:
        assert stderr.text == ""


@pytest.mark.parametrize(
    "make",
    [
        lambda out: (out / "meta").mkdir(parents=True) or (out / "meta" / "info.json").write_text("{}"),  # LeRobot
        lambda out: out.mkdir() or (out / "notes.txt").write_text("mine"),
        lambda out: (out / "data").mkdir(parents=True) or (out / "data" / "episode_000000.parquet").write_text("x"),
        lambda out: (out / "data").mkdir(parents=True) or (out / "data" / "shard-00000.parquet").write_text("x"),
        lambda out: (out / "meta" / "sub").mkdir(parents=True),
        lambda out: out.parent.mkdir(parents=True, exist_ok=True) or out.write_text("a file"),
    ],
    ids=["foreign-info", "other-file", "foreign-shard", "shard-without-request", "folder-in-meta", "a-file"],
)
def test_generate_never_writes_into_a_folder_that_is_not_its_own(tmp_path: Path, make) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "out"
    make(out)
    before = {p: p.read_bytes() for p in sorted(tmp_path.rglob("*")) if p.is_file()}
    with pytest.raises(InvalidConfigError) as refused:
        generate(_request(out), workers=1, progress=False)
    assert refused.value.field == "out"
    after = {p: p.read_bytes() for p in sorted(tmp_path.rglob("*")) if p.is_file()}
    assert after == before  # nothing written, nothing deleted


def test_an_empty_folder_is_fine(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "empty"
    out.mkdir()
    generate(_request(out), workers=1, progress=False)
    _assert_same(reference, out)


def test_workers_zero_and_a_repeated_count_are_refused(tmp_path: Path) -> None:
    with pytest.raises(InvalidConfigError) as refused:
        generate(_request(tmp_path / "zero"), workers=0, progress=False)
    assert refused.value.field == "workers"
    assert not (tmp_path / "zero").exists()
    with pytest.raises(InvalidConfigError, match="twice"):
        parse_counts("abrupt=2,abrupt=3")


_GENERATE_SCRIPT = """
import signal
import sys
from pathlib import Path
from safety_monitor.data.generate import GenerationRequest, generate
# As in a terminal's process: a test suite started in the background (nohup, `cmd &`) hands its
# children SIGINT ignored, and the Ctrl-C would never arrive.
signal.signal(signal.SIGINT, signal.default_int_handler)
FAST = {FAST!r}
request = GenerationRequest("talos", {{"abrupt": 6, "incipient": 4}}, Path(sys.argv[1]), seed=11, shard_size=1,
                            protocol_overrides=FAST)
try:
    generate(request, workers=2, progress=False)
except KeyboardInterrupt:
    sys.exit(130)
"""


def _start_generation(out: Path) -> subprocess.Popen[bytes]:
    # A session of its own: a SIGINT to its process group is what a terminal's Ctrl-C sends.
    script = _GENERATE_SCRIPT.format(FAST=FAST)
    return subprocess.Popen([sys.executable, "-c", script, str(out)], start_new_session=True)


def _children(pid: int) -> set[int]:
    try:
        return {int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()}
    except OSError:
        return set()


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "State:\tZ" not in status


def _wait_for(condition, timeout_s: float = 120.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.05)


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_stops_generation_and_a_resume_gives_the_same_bytes(tmp_path: Path) -> None:
    reference = tmp_path / "reference"
    request = GenerationRequest(
        "talos", {"abrupt": 6, "incipient": 4}, reference, seed=11, shard_size=1, protocol_overrides=FAST
    )
    generate(request, workers=2, progress=False)
    out = tmp_path / "interrupted"
    process = _start_generation(out)
    _wait_for(lambda: len(list((out / "data").glob("shard-*.parquet"))) >= 2)
    workers = _children(process.pid)
    os.killpg(process.pid, signal.SIGINT)
    assert process.wait(timeout=30) == 130
    _wait_for(lambda: not any(_alive(w) for w in workers), 10.0)
    kept = len(list((out / "data").glob("shard-*.parquet")))
    assert 2 <= kept < 10, "interrupted before the end"
    assert not (out / "meta" / "info.json").exists()
    summary = generate(dataclasses.replace(request, out=out), workers=2, progress=False)
    assert summary.shards_skipped == kept
    assert _files(out) == _files(reference)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_killing_the_main_process_stops_its_workers(tmp_path: Path) -> None:
    out = tmp_path / "killed"
    process = _start_generation(out)
    _wait_for(lambda: len(_children(process.pid)) >= 2)
    workers = _children(process.pid)
    process.kill()
    process.wait(timeout=10)
    _wait_for(lambda: not any(_alive(w) for w in workers), 10.0)


def test_an_episodes_fault_time_is_its_first_faults_onset(small_dataset: Path) -> None:
    """An intermittent episode's windows are labelled, and its lead and response times measured,
    from the first of its two faults (the last one's onset left the windows between them safe)."""
    episodes = load_dataset(small_dataset).episodes
    intermittent = [e for e in episodes if e["fault_type"] == "intermittent"]
    assert intermittent, "the small set has intermittent episodes"
    for episode in episodes:
        times = episode["fault_times_s"]
        assert isinstance(times, list) and episode["fault_time_s"] == min(times) == times[0]
    assert all(len(e["fault_times_s"]) == 2 for e in intermittent)  # type: ignore[arg-type]


def test_the_fall_fractions_by_sector_are_in_azimuth_order_and_leave_intermittent_out() -> None:
    """info.json's summary_by_sector: "45" and "90" after "0", not after "315" (string order);
    an intermittent episode, whose fall depends on two pushes, in no sector's fraction."""
    from safety_monitor.data.generate import _fall_fractions
    from safety_monitor.data.protocol import sector_name

    episodes: list[dict[str, object]] = [
        {"fault_type": "abrupt", "direction_deg": d, "fell": d >= 180, "body": "torso_2_link"}
        for d in (0.0, 45.0, 90.0, 180.0, 315.0, 100.0)
    ]
    episodes.append({"fault_type": "intermittent", "direction_deg": 0.0, "fell": True, "body": "torso_2_link"})
    by_sector = _fall_fractions(episodes, lambda e: sector_name(float(e["direction_deg"])))  # type: ignore[arg-type]
    assert list(by_sector) == ["0", "45", "90", "180", "315"]
    assert by_sector["0"] == {"trajectories": 1, "fall_fraction": 0.0}
    assert by_sector["90"]["trajectories"] == 2 and by_sector["180"]["fall_fraction"] == 1.0
    assert _fall_fractions(episodes, lambda e: str(e["body"])) == {
        "torso_2_link": {"trajectories": 6, "fall_fraction": 2 / 6}
    }


def test_a_hardware_like_push_too_short_for_its_edges_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    """A 40 ms abrupt push in the hardware-like domain (its pushes rise and fall over 25 ms each)
    was taken, then refused in the draw naming edge_s, a field no one can set, after out/ was made."""
    out = tmp_path / "set"
    with pytest.raises(InvalidConfigError) as refused:
        _request(out, domain="hardware-like", protocol_overrides={**FAST, "abrupt_duration_s": 0.04})
    assert refused.value.field == "abrupt_duration_s" and not out.exists()


def test_a_resume_keeps_no_shard_of_another_seed_or_place(reference: Path, tmp_path: Path) -> None:
    """With no digest recorded (shards.json gone), a shard from another seed's set, or one copied
    over its neighbour, was kept as it was: the set mixed seeds, or would not load."""
    other = tmp_path / "other"
    generate(_request(other, seed=12), workers=1, progress=False)
    for name, source in (
        ("shard-00001.parquet", other / "data" / "shard-00001.parquet"),
        ("shard-00001.parquet", reference / "data" / "shard-00000.parquet"),
    ):
        out = tmp_path / f"mixed-{source.parent.parent.name}"
        shutil.copytree(reference, out)
        (out / "meta" / "info.json").unlink()
        for progress in (out / "meta").glob("shards.json"):
            progress.unlink()
        shutil.copyfile(source, out / "data" / name)
        summary = generate(_request(out), workers=1, progress=False)
        assert (summary.shards_replaced, summary.shards_skipped) == (1, 1)
        _assert_same(reference, out)


def test_a_ray_run_that_fails_cancels_its_tasks_in_a_ray_started_by_the_caller(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Only a Ray that generate started was shut down: in the caller's, the queued tasks went on
    writing shards after generate had raised and released the folder's lock."""
    ray = pytest.importorskip("ray")
    _digest_fails_at(1, monkeypatch)
    out = tmp_path / "ray-failing"
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        with pytest.raises(OSError, match="No space left"):
            generate(_request(out, counts={"abrupt": 4}, shard_size=1), workers=1, executor="ray", progress=False)
        written = sorted(p.name for p in (out / "data").glob("shard-*.parquet"))
        time.sleep(3.0)  # a task left running writes the next shard meanwhile
        assert sorted(p.name for p in (out / "data").glob("shard-*.parquet")) == written
    finally:
        ray.shutdown()

"""Dataset generation: draw the episodes, simulate them shard by shard on local processes or Ray.

Every episode's seed is spawned from the request's seed (numpy SeedSequence), so an episode is the
same whatever the executor, the worker count or the order shards finish in. A shard already on
disk is skipped, which makes an interrupted run resumable; a rerun with another request into the
same folder is refused.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import time
from collections.abc import Callable, Generator, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from controller.gains import gains_for
from robots import load_spec
from robots.errors import InvalidConfigError
from robots.numbers import is_integer, is_number
from robots.pinocchio_model import build_pinocchio_model
from robots.scene import build_scene
from safety_monitor.atomic_write import write_atomic_bytes
from safety_monitor.data.dataset import (
    DatasetError,
    features_info,
    file_sha256,
    read_shard,
    shard_name,
    write_shard,
)
from safety_monitor.data.dataset_checks import PERIOD_TOLERANCE, DatasetCheckError, check_dataset
from safety_monitor.data.episode import simulate_episode
from safety_monitor.data.protocol import (
    DOMAINS,
    FAULT_TYPES,
    HARDWARE_EDGE_S,
    EpisodeSpec,
    FaultProtocol,
    calibrated_protocol,
    draw_episode,
    episode_seeds,
    sector_name,
)
from safety_monitor.data.provenance import dependency_versions, simulation_sha256
from safety_monitor.data.runner import body_id
from safety_monitor.data.schema import FORMAT_VERSION
from safety_monitor.data.states import check_state, default_state
from safety_monitor.progress import progress_bar
from safety_monitor.workers import SINGLE_THREAD_ENV, worker_pool

EXECUTORS = ("local", "ray")


def parse_counts(text: str) -> dict[str, int]:
    """``abrupt=900,incipient=900,intermittent=100`` -> counts by fault type."""
    counts: dict[str, int] = {}
    for item in text.split(","):
        name, _, value = item.strip().partition("=")
        if name not in FAULT_TYPES:
            raise InvalidConfigError(f"unknown fault type {name!r} in --count; use {', '.join(FAULT_TYPES)}", "count")
        if name in counts:
            raise InvalidConfigError(f"--count names {name} twice", "count")
        try:
            counts[name] = int(value)
        except ValueError:
            raise InvalidConfigError(f"--count {name}={value!r} is not an integer", "count") from None
    return counts


@dataclass(frozen=True)
class GenerationRequest:
    """What to generate. Validated on construction, before any simulation."""

    robot: str
    counts: dict[str, int]
    out: Path
    seed: int = 0
    domain: str = "nominal"
    shard_size: int = 20
    directions: str = "omni"  # or "sagittal": the paper's protocol (its Table I)
    protocol_overrides: dict[str, object] = field(default_factory=dict)
    state: str | None = None  # "true" or "estimated"; None: the domain's default (default_state)

    def __post_init__(self) -> None:
        load_spec(self.robot)  # names the field when the robot is unknown
        if self.domain in DOMAINS:
            object.__setattr__(self, "state", check_state(self.state or default_state(self.domain)))
        if not isinstance(self.counts, dict) or not self.counts:
            raise InvalidConfigError("count must map fault types to episode counts, and name at least one", "count")
        counts: dict[str, int] = {}
        for name, count in self.counts.items():
            if name not in FAULT_TYPES:
                raise InvalidConfigError(f"unknown fault type {name!r}", "count")
            counts[name] = _whole_number(count, f"count of {name}", "count", 1)
        object.__setattr__(self, "counts", counts)  # NumPy integers as ints: the request is JSON
        if self.domain not in DOMAINS:
            raise InvalidConfigError(f"unknown domain {self.domain!r}; use {', '.join(DOMAINS)}", "domain")
        object.__setattr__(self, "shard_size", _whole_number(self.shard_size, "shard_size", "shard_size", 1))
        object.__setattr__(self, "seed", _whole_number(self.seed, "seed", "seed", 0))
        if not isinstance(self.protocol_overrides, dict):
            raise InvalidConfigError("protocol_overrides must map FaultProtocol fields to values", "protocol_overrides")
        for name in ("robot", "directions"):  # the request's own fields: an override contradicts them
            if name in self.protocol_overrides:
                raise InvalidConfigError(
                    f"protocol_overrides cannot set {name}: give the request's {name} instead", "protocol_overrides"
                )
        protocol = self.protocol()  # validates the overrides (negative forces, NaN times, ...)
        if self.domain == "hardware-like" and protocol.abrupt_duration_s < 2 * HARDWARE_EDGE_S:
            # Its rise and fall would not fit: refused in the draw, after out/ was made.
            raise InvalidConfigError(
                f"abrupt_duration_s must be at least {2 * HARDWARE_EDGE_S} s in the hardware-like domain (its pushes "
                f"rise and fall over {HARDWARE_EDGE_S} s each), got {protocol.abrupt_duration_s}",
                "abrupt_duration_s",
            )
        scene = build_scene(load_spec(self.robot))
        for body in {protocol.body, *protocol.links} - {None}:
            body_id(scene, str(body))  # the runner's check, before any simulation
        # The true state is sampled on plant steps, the estimate on control ticks.
        step_s = scene.model.opt.timestep if self.state == "true" else 1.0 / gains_for(self.robot).rate_hz
        check_sample_rate(protocol.sample_rate_hz, float(step_s), str(self.state))

    def protocol(self) -> FaultProtocol:
        return calibrated_protocol(load_spec(self.robot), self.directions, **self.protocol_overrides)

    def episodes(self) -> list[EpisodeSpec]:
        total = sum(self.counts.values())
        seeds = episode_seeds(self.seed, total)
        protocol = self.protocol()
        kinds = [k for k in FAULT_TYPES for _ in range(self.counts.get(k, 0))]
        state = str(self.state)
        return [draw_episode(protocol, kind, i, seeds[i], self.domain, state) for i, kind in enumerate(kinds)]

    def to_json(self) -> dict[str, object]:
        """What ``meta/request.json`` holds: the request and what makes it (a resume by other
        simulation code or other libraries could simulate its shards differently:
        :mod:`safety_monitor.data.provenance`)."""
        from safety_monitor import __version__

        return {
            "format_version": FORMAT_VERSION,
            "library_version": __version__,
            "simulation_sha256": simulation_sha256(),
            "dependencies": dependency_versions(),
            "robot": self.robot,
            "counts": self.counts,
            "seed": self.seed,
            "domain": self.domain,
            "state": self.state,
            "directions": self.directions,
            "shard_size": self.shard_size,
            "protocol": self.protocol().to_json(),
        }


def check_sample_rate(rate_hz: float, step_s: float, state: str) -> None:
    """Refuse a sample rate whose samples, taken on the first ``step_s`` grid point at or after each
    sample time, would be more than the loader's tolerance (``PERIOD_TOLERANCE``) off their period:
    a set that generated for hours and could not be loaded (150 Hz on 1 ms plant steps: 6 and 7 ms
    apart for 6.7)."""
    period = 1.0 / rate_hz
    ratio = period / step_s
    if abs(ratio - round(ratio)) > 1e-6 and step_s > PERIOD_TOLERANCE * period:
        rates = [f"{1.0 / (k * step_s):g}" for k in (1, 2, 4, 5, 10, 20, 25) if 1.0 / (k * step_s) <= 1000]
        raise InvalidConfigError(
            f"sample_rate_hz {rate_hz:g} does not fit the {state} state's {step_s * 1e3:g} ms steps (its samples "
            f"would not be evenly spaced); use a rate whose period is a multiple of them, such as {', '.join(rates)} "
            f"Hz, or at most {PERIOD_TOLERANCE / step_s:g} Hz",
            "sample_rate_hz",
        )


def _whole_number(value: object, what: str, name: str, least: int) -> int:
    """``value`` as an int (Python's or NumPy's, not a bool or a float) of at least ``least``."""
    if not is_number(value) or isinstance(value, float | np.floating):
        raise InvalidConfigError(f"{what} must be a whole number, got {value!r}", name)
    if value < least:
        raise InvalidConfigError(f"{what} must be at least {least}, got {value}", name)
    return int(value)


@dataclass(frozen=True)
class ShardJob:
    robot: str
    index: int
    path: str
    protocol: FaultProtocol
    episodes: tuple[EpisodeSpec, ...]


@dataclass(frozen=True)
class ShardDone:
    index: int
    wall_s: float
    episodes: list[dict[str, object]]


def _check_kept_shard(name: str, episodes: list[dict[str, object]], chunk: tuple[EpisodeSpec, ...]) -> None:
    """A shard a resume keeps must hold the episodes its place in the request draws (one copied
    from another seed's set, or over another shard, was kept and the set mixed)."""
    found = [
        (e.get("episode_index"), e.get("seed"), e.get("fault_type"), e.get("domain"), e.get("state")) for e in episodes
    ]
    drawn = [(e.index, e.seed, e.fault_type, e.domain, e.state) for e in chunk]
    if found != drawn:
        raise DatasetError(f"{name} does not hold the episodes this request draws for it", name)


def _identity(request: GenerationRequest, protocol: FaultProtocol) -> dict[str, object]:
    """The fields of info.json that say what ``request`` draws, in their order there (with the
    protocol, what :func:`check_dataset` reads of it for a shard kept by a resume)."""
    return {
        "robot": request.robot,
        "domain": request.domain,
        "state": request.state,
        "directions": request.directions,
        "fps": protocol.sample_rate_hz,
        "seed": request.seed,
        "counts": request.counts,
    }


def run_shard(job: ShardJob) -> ShardDone:
    """Simulate one shard's episodes and write the shard (the unit of work of every executor)."""
    start = time.perf_counter()
    trajectories = [simulate_episode(job.robot, job.protocol, e) for e in job.episodes]
    write_shard(Path(job.path), trajectories)
    return ShardDone(job.index, time.perf_counter() - start, [t.meta for t in trajectories])


def _local(jobs: list[ShardJob], workers: int) -> Generator[ShardDone]:
    from concurrent.futures import as_completed

    if not jobs:
        return
    with worker_pool(min(workers, len(jobs))) as pool:
        futures = [pool.submit(run_shard, job) for job in jobs]
        for future in as_completed(futures):
            yield future.result()


# How long a stopped Ray run waits for its cancelled tasks to end [s].
RAY_CANCEL_WAIT_S = 30.0


def _ray(jobs: list[ShardJob], workers: int, address: str | None) -> Generator[ShardDone]:
    try:
        import ray
    except ImportError as exc:
        raise InvalidConfigError("the ray executor needs: pip install 'safety-monitor[ray]'", "executor") from exc
    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    pending: list[object] = []
    try:
        remote = ray.remote(num_cpus=1, runtime_env={"env_vars": SINGLE_THREAD_ENV})(run_shard)
        pending = [remote.remote(job) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        # Stopped on an error or Ctrl-C in a Ray that the caller started too: its tasks wrote shards
        # into the folder after generate had raised and released the lock.
        for ref in pending:
            ray.cancel(ref, force=True)
        if pending:
            ray.wait(pending, num_returns=len(pending), timeout=RAY_CANCEL_WAIT_S)
        if started:
            ray.shutdown()


@dataclass(frozen=True)
class GenerationSummary:
    out: str
    episodes: int
    shards_simulated: int
    shards_skipped: int
    wall_s: float
    by_fault_type: dict[str, dict[str, float]]
    shards_replaced: int = 0  # found on disk but corrupt or modified, simulated again


def generate(
    request: GenerationRequest,
    workers: int | None = None,
    executor: str = "local",
    address: str | None = None,
    progress: bool = True,
) -> GenerationSummary:
    """Generate (or finish generating) the dataset of ``request`` into ``request.out``;
    ``progress``: a bar of shards on stderr (a terminal's only)."""
    if executor not in EXECUTORS:
        raise InvalidConfigError(f"unknown executor {executor!r}; use local or ray", "executor")
    if address is not None and executor != "ray":
        raise InvalidConfigError("address is a Ray cluster's: give executor ray with it", "address")
    if workers is None:
        workers = os.cpu_count() or 1
    if not is_integer(workers) or workers <= 0:
        raise InvalidConfigError(f"workers must be a positive integer, got {workers!r}", "workers")
    workers = int(workers)
    started = time.perf_counter()
    out = Path(request.out)
    check_out_folder(out)
    meta, data = out / "meta", out / "data"
    try:
        meta.mkdir(parents=True, exist_ok=True)
        data.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent that is a file, no permission: a traceback before
        raise InvalidConfigError(
            f"--out {out}: cannot make the data set's folders ({exc.strerror or exc})", "out"
        ) from exc
    with _exclusive_lock(meta / LOCK_FILE, out):
        request_path = meta / "request.json"
        payload = json.dumps(request.to_json(), indent=2, sort_keys=True)
        episodes = request.episodes()  # every draw checked before the folder is claimed
        if (
            request_path.is_file()
            and request_path.read_text() != payload
            and not _same_but_unrecorded_release(request_path, request.to_json())
        ):
            _refuse_other_request(out, request_path, request.to_json())
        write_atomic_bytes(request_path, payload.encode())

        protocol = request.protocol()
        jobs, skipped, replaced, done_meta = [], 0, 0, {}
        spec = load_spec(request.robot)
        model = build_pinocchio_model(spec)
        features = features_info(model.nq, model.nv, request.state == "estimated")
        digests = _recorded_digests(meta)
        for index, first in enumerate(range(0, len(episodes), request.shard_size)):
            path = data / shard_name(index)
            chunk = tuple(episodes[first : first + request.shard_size])
            if path.is_file():
                recorded = digests.get(path.name)
                try:
                    if recorded is not None and file_sha256(path) != recorded:
                        raise DatasetError(f"{path.name} does not match its recorded digest", path.name)
                    table, shard_episodes = read_shard(path, features)
                    _check_kept_shard(path.name, shard_episodes, chunk)
                    if recorded is None:  # no digest vouches for it: the loader's checks now, not after the run
                        try:
                            check_dataset(
                                {**_identity(request, protocol), "protocol": protocol.to_json()},
                                shard_episodes,
                                table,
                                path.name,
                                whole=False,
                            )
                        except DatasetCheckError as exc:
                            raise DatasetError(str(exc), exc.field) from exc
                    done_meta[index] = shard_episodes
                    digests[path.name] = recorded or file_sha256(path)
                    skipped += 1
                    continue
                except DatasetError:
                    path.unlink()  # a bad or modified shard is simulated again (the same bytes: same seeds)
                    digests.pop(path.name, None)
                    replaced += 1
            jobs.append(ShardJob(request.robot, index, str(path), protocol, chunk))
        for stale in data.glob(".shard-*.tmp-*"):
            stale.unlink()  # left by an interrupted run
        progress_path = meta / PROGRESS_FILE
        write_atomic_bytes(progress_path, _digests_json(digests))

        runner = _local(jobs, workers) if executor == "local" else _ray(jobs, workers, address)
        # Closed on an error here too (a shard's digest that cannot be recorded): the workers are
        # stopped, not left simulating every remaining shard for nobody.
        with (
            contextlib.closing(runner),
            progress_bar(len(jobs) + skipped, f"generate {request.robot}", "shard", progress, skipped) as bar,
        ):
            for result in runner:
                done_meta[result.index] = result.episodes
                name = shard_name(result.index)
                digests[name] = file_sha256(data / name)
                write_atomic_bytes(progress_path, _digests_json(digests))  # a resume checks the shard against it
                bar.update()

        all_meta = [e for i in sorted(done_meta) for e in done_meta[i]]
        by_type: dict[str, dict[str, float]] = {}
        for kind in FAULT_TYPES:
            chosen = [e for e in all_meta if e["fault_type"] == kind]
            if chosen:
                by_type[kind] = {
                    "trajectories": len(chosen),
                    "fall_fraction": float(np.mean([bool(e["fell"]) for e in chosen])),
                }
        by_sector = _fall_fractions(all_meta, lambda e: sector_name(float(e["direction_deg"])))  # type: ignore[arg-type]
        by_link = _fall_fractions(all_meta, lambda e: str(e["body"]))
        from safety_monitor import __version__

        info = {
            "format_version": FORMAT_VERSION,
            "library_version": __version__,
            "simulation_sha256": simulation_sha256(),
            "dependencies": dependency_versions(),
            **_identity(request, protocol),
            "episodes": len(all_meta),
            "shards": [shard_name(i) for i in sorted(done_meta)],
            # Checked on load: a flipped bit in a shard can still parse as finite, plausible numbers.
            "shard_sha256": {shard_name(i): digests[shard_name(i)] for i in sorted(done_meta)},
            "features": features,
            "protocol": protocol.to_json(),
            "summary": by_type,
            "summary_by_sector": by_sector,
            "summary_by_link": by_link,
        }
        lines = "".join(json.dumps(e) + "\n" for e in all_meta)
        write_atomic_bytes(meta / "episodes.jsonl", lines.encode())
        write_atomic_bytes(meta / "info.json", json.dumps(info, indent=2).encode())
        progress_path.unlink(missing_ok=True)  # info.json's shard_sha256 holds the digests now
        return GenerationSummary(
            str(out), len(all_meta), len(jobs), skipped, time.perf_counter() - started, by_type, replaced
        )


# Held (an exclusive flock) by the run that writes into the folder, for the whole run: a second
# generate into the same --out is refused, not interleaved with the first (two seeds' shards under
# one request, or one run's sweep deleting the other's shard being written).
LOCK_FILE = "generate.lock"


@contextlib.contextmanager
def _exclusive_lock(path: Path, out: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` for the block, or refuse ``out`` if another process holds
    it (POSIX ``flock``: released by the kernel when the holder exits, however it exits; where
    there is no ``fcntl`` (Windows) nothing is locked)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on Linux or macOS
        yield
        return
    with open(path, "a+") as handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise InvalidConfigError(
                f"{out} is being written by another generate ({holder}): wait for it to finish, or choose "
                "another --out",
                "out",
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


# The digests of the shards written so far, while a generation runs (info.json's shard_sha256 once
# it has finished): a resume simulates again a shard that no longer matches its digest.
PROGRESS_FILE = "shards.json"


def _digests_json(digests: dict[str, str]) -> bytes:
    return json.dumps(dict(sorted(digests.items())), indent=2).encode()


def _recorded_digests(meta: Path) -> dict[str, str]:
    """The shard digests recorded by the run that this one resumes: the progress file where there
    is one (the newest record: a run seeds it from the shards it kept), else a finished set's
    info.json; a record that cannot be read checks nothing (each shard is still read and
    validated whole)."""
    for name, key in ((PROGRESS_FILE, None), ("info.json", "shard_sha256")):
        try:
            record = json.loads((meta / name).read_text())
        except (OSError, ValueError):
            continue
        digests = record.get(key) if key is not None and isinstance(record, dict) else record
        if isinstance(digests, dict):
            return {str(k): str(v) for k, v in digests.items()}
    return {}


def _same_but_unrecorded_release(request_path: Path, wanted: dict[str, object]) -> bool:
    """Whether the request on disk is ``wanted`` but for a ``protocol.sole_release`` it does not
    record, ``wanted`` asking for none: a set begun before the sole release, resumed without it."""
    try:
        found = json.loads(request_path.read_text())
    except (OSError, ValueError):
        return False
    protocol = wanted.get("protocol")
    if not isinstance(found, dict) or not isinstance(found.get("protocol"), dict) or not isinstance(protocol, dict):
        return False
    if "sole_release" in found["protocol"] or protocol.get("sole_release") is not False:
        return False
    as_json = json.loads(json.dumps(wanted))  # tuples as lists, as the file has them
    return {**found, "protocol": {**found["protocol"], "sole_release": False}} == as_json


def _refuse_other_request(out: Path, request_path: Path, wanted: dict[str, object]) -> None:
    """Refuse to finish a data set begun by another request, saying which field differs (a
    version first: the shards made by another version may not be the ones this one makes)."""
    try:
        found = json.loads(request_path.read_text())
    except (OSError, ValueError):
        found = None
    if not isinstance(found, dict):
        raise InvalidConfigError(f"{request_path} cannot be read: choose another --out", "out")
    wanted = json.loads(json.dumps(wanted))  # tuples as lists, as the file has them
    for key in ("format_version", "library_version"):
        if found.get(key) != wanted[key]:
            begun = f"{key.replace('_', ' ')} {found[key]}" if key in found else f"a version that recorded no {key}"
            raise InvalidConfigError(
                f"{out} was begun by {begun}, this is {key.replace('_', ' ')} {wanted[key]}: finish it with that "
                "version or generate it again into another --out",
                "out",
            )
    if found.get("simulation_sha256") != wanted["simulation_sha256"]:
        begun = str(found["simulation_sha256"])[:12] if found.get("simulation_sha256") else "not recorded"
        this = str(wanted["simulation_sha256"])[:12]
        raise InvalidConfigError(
            f"{out} was begun by other simulation code (its sources' sha256 {begun}, this checkout's {this}): "
            "its shards would mix two simulators; finish it with that checkout or generate it again into another --out",
            "out",
        )
    found_versions, wanted_versions = found.get("dependencies"), wanted["dependencies"]
    if found_versions != wanted_versions:
        assert isinstance(wanted_versions, dict)
        recorded = found_versions if isinstance(found_versions, dict) else {}
        differ = [
            f"{name} {recorded.get(name, 'not recorded')} -> {version}"
            for name, version in wanted_versions.items()
            if recorded.get(name) != version
        ] or ["the set of libraries recorded"]
        raise InvalidConfigError(
            f"{out} was begun on other libraries ({', '.join(differ)}): finish it with those or generate it "
            "again into another --out",
            "out",
        )
    differ = sorted(k for k in set(found) | set(wanted) if found.get(k) != wanted.get(k))
    found_protocol, wanted_protocol = found.get("protocol"), wanted.get("protocol")
    if isinstance(found_protocol, dict) and isinstance(wanted_protocol, dict):
        differ = [k for k in differ if k != "protocol"] + [
            f"protocol.{k}"
            for k in sorted(set(found_protocol) | set(wanted_protocol))
            if found_protocol.get(k) != wanted_protocol.get(k)
        ]
        if "sole_release" not in found_protocol and wanted_protocol.get("sole_release"):
            raise InvalidConfigError(
                f"{out} was begun before the standing controller's sole release (its request records no "
                f"protocol.sole_release; {', '.join(differ)} differ): finish it with generate --no-sole-release "
                "(protocol_overrides={'sole_release': False}) or generate it again into another --out",
                "out",
            )
    raise InvalidConfigError(
        f"{out} holds a dataset of another request (its {', '.join(differ)} differ); choose another --out", "out"
    )


_META_FILES = ("request.json", "info.json", "episodes.jsonl", PROGRESS_FILE, LOCK_FILE)
_SHARD = re.compile(r"shard-\d{5,}\.parquet")  # five digits, more past shard 99999 (dataset.shard_name)
_TEMPORARY = re.compile(r"\.(shard-\d{5,}\.parquet|request\.json|info\.json|episodes\.jsonl|shards\.json)\.tmp-\d+")


def check_out_folder(out: Path) -> None:
    """Refuse an ``--out`` that holds anything but a data set of this library's own (finished or
    not): generate deletes and rewrites what it finds there, so a foreign folder (a LeRobot data
    set, an older data set of ours without ``meta/request.json``, anything else) is never touched.
    An empty or missing folder is fine."""
    if not out.exists():
        return
    if not out.is_dir():
        raise InvalidConfigError(f"--out {out} is a file, not a folder", "out")
    advice = "choose another --out (generate writes into an empty folder or a data set it started)"
    foreign = sorted(p.name for p in out.iterdir() if p.name not in ("meta", "data"))
    if foreign:
        raise InvalidConfigError(f"{out} holds {foreign[0]!r}, which no data set of this library has: {advice}", "out")
    allowed_in: dict[str, tuple[str, ...]] = {"meta": _META_FILES, "data": ()}
    for sub, allowed in allowed_in.items():
        folder = out / sub
        if folder.exists() and not folder.is_dir():
            raise InvalidConfigError(f"{folder} is a file, not a folder: {advice}", "out")
        for path in sorted(folder.iterdir()) if folder.is_dir() else []:
            name = path.name
            ours = name in allowed or _TEMPORARY.fullmatch(name) or (sub == "data" and _SHARD.fullmatch(name))
            if ours and path.is_file():
                continue
            raise InvalidConfigError(
                f"{out} holds {sub}/{name}, which no data set of this library has: {advice}", "out"
            )
    meta = out / "meta"
    if (meta / "info.json").exists() and not (meta / "request.json").exists():
        raise InvalidConfigError(
            f"{out} holds a data set that this library did not start (meta/info.json without meta/request.json): "
            f"{advice}",
            "out",
        )
    if not (meta / "request.json").exists() and any((out / "data").glob("shard-*.parquet")):
        raise InvalidConfigError(f"{out} holds shards without meta/request.json: {advice}", "out")


def _fall_fractions(
    episodes: list[dict[str, object]], key: Callable[[dict[str, object]], str]
) -> dict[str, dict[str, float]]:
    groups: dict[str, list[bool]] = {}
    for e in episodes:
        if e["fault_type"] != "intermittent":
            groups.setdefault(key(e), []).append(bool(e["fell"]))
    # Sectors in azimuth order ("45" before "90", not after "315"), links by name.
    order = sorted(groups, key=lambda k: (0, float(k), "") if k.replace(".", "", 1).isdigit() else (1, 0.0, k))
    return {k: {"trajectories": len(groups[k]), "fall_fraction": float(np.mean(groups[k]))} for k in order}


def summary_json(summary: GenerationSummary) -> dict[str, object]:
    return asdict(summary)

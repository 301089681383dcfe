"""The fault protocol of the paper, calibrated per robot, and the random draw of one episode.

Every episode starts with a small warm-up impulse; the fault comes at a uniformly random time
2-3.5 s after it. Abrupt: 0.075 s impulse; incipient: trapezoid at a fixed slope, plateau held 1 s;
intermittent: two faults, each abrupt or incipient, the first in the safe range, the second in the
full range, their application windows 2 s apart. Force ranges come from the measured
push-recovery thresholds (:mod:`safety_monitor.data.calibration`): 0 to 2x the threshold, so that about
half the abrupt and half the incipient episodes fall. The paper's Digit ranges (48 kg: warm-up
0-202.4 N, abrupt 0-414.8 N, incipient 480 N/s with plateau 0-57.6 N) are the model.

Two ways to aim the pushes. ``sagittal`` (the paper's, for its Table I): every push forward on the
torso. ``omni``: each push (the warm-up on the torso, each fault on its own link) draws its azimuth
uniformly in [0, 360) deg and a fault its link uniformly from the robot's pushed links, its force
range scaled to that link's and azimuth's threshold, so that about half the episodes fall in
every direction and for every link.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field
from dataclasses import fields as dataclass_fields

import numpy as np

from robots.errors import InvalidConfigError
from robots.numbers import finite_float, is_number
from robots.spec import RobotSpec
from safety_monitor.data.calibration import MEASURED_THRESHOLDS_N, interpolate_azimuth, link_grid, threshold_n
from safety_monitor.data.faults import ABRUPT_DURATION_S, INCIPIENT_HOLD_S, Push
from safety_monitor.data.runner import AFTER_FALL_S, SETTLE_S, UNDECIDED_S
from safety_monitor.data.simulate import incipient_slope_nps
from safety_monitor.data.states import check_state

FAULT_TYPES = ("abrupt", "incipient", "intermittent")
DOMAINS = ("nominal", "hardware-like")
# The rise and fall of a hardware-like abrupt push [s] (a pole, not a hammer).
HARDWARE_EDGE_S = 0.025


DIRECTIONS = ("sagittal", "omni")
# Force ranges as multiples of the threshold: a fault 0-2x, the first fault of an intermittent
# episode 0-0.8x (20 % under: the warm-up still rings a little), the warm-up 0-0.4x the abrupt one.
FAULT_RANGE = 2.0
SAFE_RANGE = 0.8
WARMUP_RANGE = 0.4


def _pair(name: str, value: object, unit: str) -> tuple[float, float]:
    """``value`` as a (low, high) pair of finite numbers with 0 <= low <= high."""
    if not isinstance(value, tuple | list) or len(value) != 2 or not all(is_number(x) for x in value):
        raise InvalidConfigError(f"{name} must be a (low, high) pair of numbers [{unit}], got {value!r}", name)
    low, high = (float(x) for x in value)
    if not (np.isfinite(low) and np.isfinite(high) and 0 <= low <= high):
        raise InvalidConfigError(f"{name} must be 0 <= low <= high [{unit}], both finite, got {value}", name)
    return low, high


def _check_range(name: str, value: tuple[float, float]) -> None:
    _pair(name, value, "N")


@dataclass(frozen=True)
class FaultProtocol:
    """How faults are drawn for one robot. Forces in [N], times in [s], rates in [Hz]."""

    robot: str
    abrupt_range_n: tuple[float, float]
    incipient_range_n: tuple[float, float]
    abrupt_safe_range_n: tuple[float, float]
    incipient_safe_range_n: tuple[float, float]
    warmup_range_n: tuple[float, float]
    incipient_slope_nps: float
    abrupt_duration_s: float = ABRUPT_DURATION_S
    incipient_hold_s: float = INCIPIENT_HOLD_S
    warmup_time_s: float = 0.5
    fault_delay_s: tuple[float, float] = (2.0, 3.5)
    intermittent_gap_s: float = 2.0
    direction_deg: float = 0.0
    body: str | None = None  # None: the robot spec's torso
    sample_rate_hz: float = 40.0
    # The runner's rules (safety_monitor.data.runner.RunRules): an episode runs settle_s after its
    # last fault ends, or after_fall_s after a fall, or up to undecided_s longer while going down.
    settle_s: float = SETTLE_S
    after_fall_s: float = AFTER_FALL_S
    undecided_s: float = UNDECIDED_S
    calibration: dict[str, float] = field(default_factory=dict)
    directions: str = "sagittal"
    # omni: the pushed links (the first, the torso, also takes the warm-up) and, per fault type
    # and link, the threshold [N] by azimuth [deg]. The *_range_n fields then serve the sagittal
    # draws only: omni ranges are multiples of these thresholds (FAULT_RANGE, SAFE_RANGE, ...).
    links: tuple[str, ...] = ()
    link_thresholds_n: dict[str, dict[str, list[tuple[float, float]]]] = field(default_factory=dict)
    # The standing controller releases a sole the robot lifts (controller.sole_release); the data
    # sets made before 2026-12-24 were made without (their request.json has no such field).
    sole_release: bool = True

    def __post_init__(self) -> None:
        for name, value in vars(self).items():  # NumPy scalars as Python floats: the protocol is JSON
            if isinstance(value, np.generic) and is_number(value):
                object.__setattr__(self, name, float(value))
            elif isinstance(value, tuple | list) and any(isinstance(x, np.generic) for x in value):
                object.__setattr__(self, name, tuple(float(x) if is_number(x) else x for x in value))
        if self.directions not in DIRECTIONS:
            raise InvalidConfigError(
                f"unknown directions {self.directions!r}; use one of {', '.join(DIRECTIONS)}", "directions"
            )
        if self.directions == "omni":
            if not self.links:
                raise InvalidConfigError("an omni protocol needs at least one pushed link", "links")
            for kind in ("abrupt", "incipient"):
                for link in self.links:
                    _check_grid(kind, link, self.link_thresholds_n.get(kind, {}).get(link))
        for name in (
            "abrupt_range_n",
            "incipient_range_n",
            "abrupt_safe_range_n",
            "incipient_safe_range_n",
            "warmup_range_n",
        ):
            _check_range(name, getattr(self, name))
        _pair("fault_delay_s", self.fault_delay_s, "s")
        # Each number finite (NaN fails every comparison) and on the right side of its bound.
        for name, least, strict in (
            ("incipient_slope_nps", 0.0, True),
            ("abrupt_duration_s", 0.0, True),
            ("sample_rate_hz", 0.0, True),
            ("incipient_hold_s", 0.0, False),
            ("warmup_time_s", 0.0, False),
            ("intermittent_gap_s", 0.0, False),
            ("settle_s", 0.0, False),
            ("after_fall_s", 0.0, False),
            ("undecided_s", 0.0, False),
            ("direction_deg", -math.inf, False),
        ):
            value = getattr(self, name)
            if finite_float(value) is None or value < least or (strict and value == least):
                bound = "" if least == -math.inf else f" {'>' if strict else '>='} {least:g}"
                raise InvalidConfigError(f"{name} must be a finite number{bound}, got {value!r}", name)
        if not self.sample_rate_hz <= 1000:
            rate = self.sample_rate_hz
            raise InvalidConfigError(f"sample_rate_hz must be at most 1000 Hz, got {rate}", "sample_rate_hz")
        if isinstance(self.sole_release, np.bool_):
            object.__setattr__(self, "sole_release", bool(self.sole_release))
        if not isinstance(self.sole_release, bool):
            raise InvalidConfigError(f"sole_release must be True or False, got {self.sole_release!r}", "sole_release")
        if self.body is not None and not isinstance(self.body, str):
            raise InvalidConfigError(f"body must be a link's name, got {self.body!r}", "body")

    def to_json(self) -> dict[str, object]:
        return asdict(self)

    def link_threshold_n(self, kind: str, link: str, direction_deg: float) -> float:
        """omni: the threshold [N] of ``kind`` on ``link`` at azimuth ``direction_deg``."""
        return interpolate_azimuth(self.link_thresholds_n[kind][link], direction_deg)


def _check_grid(kind: str, link: str, grid: object) -> None:
    """One link's thresholds: (azimuth [deg], threshold [N]) pairs, the azimuths finite, in
    [0, 360) and increasing (the interpolation walks them in order: unsorted, it read 160 N for
    200 N at 45 deg), the thresholds positive."""
    where = f"link_thresholds_n: {kind} on {link!r}"
    if not isinstance(grid, list | tuple) or not grid:
        raise InvalidConfigError(f"{where}: no thresholds", "link_thresholds_n")
    for point in grid:
        if not (isinstance(point, list | tuple) and len(point) == 2 and all(is_number(x) for x in point)):
            raise InvalidConfigError(
                f"{where}: each point must be [azimuth_deg, threshold_n], got {point!r:.60}", "link_thresholds_n"
            )
        azimuth, threshold = point
        if not (finite_float(azimuth) is not None and 0.0 <= azimuth < 360.0):
            raise InvalidConfigError(f"{where}: azimuth {azimuth!r} is not in [0, 360) deg", "link_thresholds_n")
        if not (finite_float(threshold) is not None and threshold > 0):
            raise InvalidConfigError(
                f"{where}: threshold {threshold!r} is not a positive number [N]", "link_thresholds_n"
            )
    azimuths = [float(p[0]) for p in grid]
    if any(b <= a for a, b in itertools.pairwise(azimuths)):
        raise InvalidConfigError(f"{where}: the azimuths must increase, got {azimuths}", "link_thresholds_n")


def sector_name(direction_deg: float, width_deg: float = 45.0) -> str:
    """The azimuth sector of ``direction_deg``, centred on multiples of ``width_deg``: with 45 deg,
    "0" holds [-22.5, 22.5), "45" holds [22.5, 67.5), and so on."""
    index = int(np.floor(((direction_deg % 360.0) + width_deg / 2) / width_deg)) % round(360.0 / width_deg)
    return f"{index * width_deg:g}"


def calibrated_protocol(spec: RobotSpec, directions: str = "omni", **overrides: object) -> FaultProtocol:
    """The paper's protocol scaled to ``spec`` from its measured thresholds: forward on the torso
    (``sagittal``) or every azimuth on every pushed link (``omni``)."""
    if spec.name not in MEASURED_THRESHOLDS_N:
        raise InvalidConfigError(f"no measured thresholds for robot {spec.name!r}", "robot")
    abrupt = threshold_n(spec.name, "abrupt", 0.0)
    incipient = threshold_n(spec.name, "incipient", 0.0)
    fields: dict[str, object] = {
        "robot": spec.name,
        "abrupt_range_n": (0.0, FAULT_RANGE * abrupt),
        "incipient_range_n": (0.0, FAULT_RANGE * incipient),
        "abrupt_safe_range_n": (0.0, SAFE_RANGE * abrupt),
        "incipient_safe_range_n": (0.0, SAFE_RANGE * incipient),
        # A warm-up that makes the robot sway without endangering it.
        "warmup_range_n": (0.0, WARMUP_RANGE * abrupt),
        "incipient_slope_nps": incipient_slope_nps(spec),
        "calibration": {"abrupt_threshold_n": abrupt, "incipient_threshold_n": incipient},
        "directions": directions,
    }
    if directions == "omni":
        fields["links"] = spec.pushed_links
        fields["link_thresholds_n"] = {
            kind: {link: link_grid(spec.name, kind, link) for link in spec.pushed_links}
            for kind in ("abrupt", "incipient")
        }
    known = {f.name for f in dataclass_fields(FaultProtocol)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise InvalidConfigError(
            f"protocol override {unknown[0]!r} is no FaultProtocol field; use one of {', '.join(sorted(known))}",
            "protocol_overrides",
        )
    fields.update(overrides)
    return FaultProtocol(**fields)  # type: ignore[arg-type]


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to simulate: its pushes, drawn from the protocol with ``seed``."""

    index: int
    seed: int
    fault_type: str
    domain: str
    warmup: Push
    faults: tuple[Push, ...]
    recorded_fault_time_s: float  # what a keyboard press would have logged (hardware-like)
    state: str = "true"  # what the controller and monitor see: STATES

    @property
    def fault_time_s(self) -> float:
        return self.faults[0].start_s

    @property
    def end_s(self) -> float:
        return self.faults[-1].end_s


def protocol_push(
    protocol: FaultProtocol,
    kind: str,
    start_s: float,
    force_n: float,
    edge_s: float = 0.0,
    direction_deg: float | None = None,
    body: str | None = None,
) -> Push:
    """A push of ``kind`` with the protocol's duration and slope, at ``direction_deg`` on ``body``
    (default: the protocol's direction and body)."""
    return Push(
        kind,
        start_s,
        force_n,
        protocol.direction_deg if direction_deg is None else direction_deg,
        duration_s=protocol.abrupt_duration_s,
        slope_nps=protocol.incipient_slope_nps,
        hold_s=protocol.incipient_hold_s,
        edge_s=edge_s if kind == "abrupt" else 0.0,
        body=protocol.body if body is None else body,
    )


def _draw_push(
    protocol: FaultProtocol, rng: np.random.Generator, kind: str, start_s: float, safe: bool, edge_s: float
) -> Push:
    """One fault of ``kind`` with its force uniform in its range (``safe``: the safe one); omni:
    its azimuth and link drawn first, the range scaled to their threshold."""
    if protocol.directions == "sagittal":
        if safe:
            bounds = {"abrupt": protocol.abrupt_safe_range_n, "incipient": protocol.incipient_safe_range_n}[kind]
        else:
            bounds = {"abrupt": protocol.abrupt_range_n, "incipient": protocol.incipient_range_n}[kind]
        return protocol_push(protocol, kind, start_s, float(rng.uniform(*bounds)), edge_s)
    scale = SAFE_RANGE if safe else FAULT_RANGE
    azimuth = float(rng.uniform(0.0, 360.0))
    link = protocol.links[int(rng.integers(len(protocol.links)))]
    force = float(rng.uniform(0.0, scale * protocol.link_threshold_n(kind, link, azimuth)))
    return protocol_push(protocol, kind, start_s, force, edge_s, azimuth, link)


def episode_seeds(seed: int, total: int) -> list[int]:
    """The seeds of a data set's ``total`` episodes, drawn from its ``seed`` (the loader checks
    each episode's against them)."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(total)]


def draw_episode(
    protocol: FaultProtocol, fault_type: str, index: int, seed: int, domain: str, state: str = "true"
) -> EpisodeSpec:
    """Draw the pushes of one episode. Every random choice comes from ``seed``."""
    check_state(state)
    if fault_type not in FAULT_TYPES:
        raise InvalidConfigError(f"unknown fault type {fault_type!r}; use one of {', '.join(FAULT_TYPES)}", "fault")
    if domain not in DOMAINS:
        raise InvalidConfigError(f"unknown domain {domain!r}; use one of {', '.join(DOMAINS)}", "domain")
    rng = np.random.default_rng(seed)
    # A pole push rises and falls over 25 ms instead of a step.
    edge_s = HARDWARE_EDGE_S if domain == "hardware-like" else 0.0
    if protocol.directions == "sagittal":
        warmup_force = float(rng.uniform(*protocol.warmup_range_n))
        warmup = protocol_push(protocol, "abrupt", protocol.warmup_time_s, warmup_force, edge_s)
    else:  # on the torso, from any side
        azimuth = float(rng.uniform(0.0, 360.0))
        torso = protocol.links[0]
        high = WARMUP_RANGE * protocol.link_threshold_n("abrupt", torso, azimuth)
        warmup_force = float(rng.uniform(0.0, high))
        warmup = protocol_push(protocol, "abrupt", protocol.warmup_time_s, warmup_force, edge_s, azimuth, torso)
    start = warmup.end_s + float(rng.uniform(*protocol.fault_delay_s))
    if fault_type == "intermittent":
        first_kind = "abrupt" if rng.random() < 0.5 else "incipient"
        first = _draw_push(protocol, rng, first_kind, start, True, edge_s)
        second_kind = "abrupt" if rng.random() < 0.5 else "incipient"
        second_start = first.end_s + protocol.intermittent_gap_s
        second = _draw_push(protocol, rng, second_kind, second_start, False, edge_s)
        faults: tuple[Push, ...] = (first, second)
    else:
        faults = (_draw_push(protocol, rng, fault_type, start, False, edge_s),)
    # A keyboard press logs the push onset within about 50 ms.
    error = float(rng.normal(0.0, 0.05)) if domain == "hardware-like" else 0.0
    return EpisodeSpec(index, seed, fault_type, domain, warmup, faults, faults[0].start_s + error, state)

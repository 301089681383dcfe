"""What made a data set's trajectories: a digest of the simulation's source code and the versions
of the libraries it runs on.

``library_version`` alone did not tell two simulators apart: it stayed 0.1.0 through every change
of the physics, the controller and the protocol, and a set begun by one checkout was finished by
another (two shards of one, two of the other: up to 2 N m apart on the same seeds). A resume is
refused unless both of these are the ones that began the set.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from importlib import metadata
from pathlib import Path

# The packages whose code decides what an episode simulates: the robots and their scenes, the
# whole-body model and the features, the controller, the protocol and the recorder.
SIMULATION_PACKAGES = ("robots", "models", "controller", "safety_monitor/data")
# The distributions the simulation runs on (their physics, solvers, models and arithmetic).
SIMULATION_DEPENDENCIES = ("mujoco", "pin", "example-robot-data", "osqp", "daqp", "qpsolvers", "numpy", "scipy")
_ROOT = Path(__file__).resolve().parents[2]
_SUFFIXES = (".py", ".xml", ".json", ".yaml", ".urdf", ".srdf")


@lru_cache(maxsize=1)
def simulation_sha256() -> str:
    """SHA-256 of the simulation packages' source files (their paths and bytes, in path order)."""
    digest = hashlib.sha256()
    for package in SIMULATION_PACKAGES:
        root = _ROOT / package
        for path in sorted(p for p in root.rglob("*") if p.suffix in _SUFFIXES and p.is_file()):
            if "__pycache__" in path.parts:
                continue
            digest.update(path.relative_to(_ROOT).as_posix().encode() + b"\0")
            digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


@lru_cache(maxsize=1)
def dependency_versions() -> dict[str, str]:
    """The installed version of each of :data:`SIMULATION_DEPENDENCIES` ("not installed" if absent)."""
    versions = {}
    for name in SIMULATION_DEPENDENCIES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions

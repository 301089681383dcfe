"""Locate example-robot-data's files at run time; nothing of it is copied into this repository.

The PyPI wheel installs the data under ``<site-packages>/cmeel.prefix/share/example-robot-data``;
a ROS or conda install elsewhere is found through ``EXAMPLE_ROBOT_DATA_DIR``.
"""

from __future__ import annotations

import os
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from robots.errors import RobotDataNotFoundError

ENV_VAR = "EXAMPLE_ROBOT_DATA_DIR"
PACKAGE_URI = "package://example-robot-data/"


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """The ``example-robot-data`` share folder (it holds ``robots/``)."""
    env = os.environ.get(ENV_VAR)
    if env:
        path = Path(env)
        if not (path / "robots").is_dir():
            raise RobotDataNotFoundError(f"{ENV_VAR}={env} has no robots/ folder", ENV_VAR)
        return path
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise RobotDataNotFoundError(
            f"example-robot-data is not installed; pip install example-robot-data or set {ENV_VAR}",
            ENV_VAR,
        ) from exc
    for file in dist.files or ():
        parts = file.parts
        if "example-robot-data" in parts and "robots" in parts:
            i = parts.index("example-robot-data")
            return Path(str(dist.locate_file(Path(*parts[: i + 1]))))
    raise RobotDataNotFoundError("example-robot-data is installed but holds no robots/ folder", ENV_VAR)


def robot_file(relative: str, field: str = "urdf") -> Path:
    """An existing file under example-robot-data's ``robots/`` folder."""
    path = example_robot_data_dir() / "robots" / relative
    if not path.is_file():
        raise RobotDataNotFoundError(f"{field} not found: {path}", field)
    return path


def resolve_package_uri(uri: str) -> Path:
    """Turn ``package://example-robot-data/...`` (as URDFs spell mesh paths) into a file path."""
    path = example_robot_data_dir() / uri[len(PACKAGE_URI) :] if uri.startswith(PACKAGE_URI) else Path(uri)
    if not path.is_file():
        raise RobotDataNotFoundError(f"mesh not found: {uri}", "mesh")
    return path

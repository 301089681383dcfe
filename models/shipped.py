"""Where the pretrained fall predictors shipped with the library live (``models/<robot>/``)."""

from __future__ import annotations

from pathlib import Path

from robots.errors import InvalidConfigError

SHIPPED_DIR = Path(__file__).resolve().parent


def shipped_model_dir(robot: str) -> Path:
    """The directory of the shipped model for ``robot`` (installed with the package)."""
    path = SHIPPED_DIR / robot
    if not (path / "model.json").is_file():
        available = sorted(p.name for p in SHIPPED_DIR.iterdir() if (p / "model.json").is_file())
        raise InvalidConfigError(
            f"no shipped model for robot {robot!r} (shipped: {', '.join(available) or 'none'}); train one with "
            "`safety-monitor train`",
            "robot",
        )
    return path

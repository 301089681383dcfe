"""The pretrained fall predictors shipped with the library, one directory per robot.

Each ``<name>/`` is a predictor directory (see :mod:`safety_monitor.runtime.predictor_files`):
``talos`` and ``g1`` (omnidirectional, the defaults, trained on the true state; also the
defaults on ``--state estimated``: ``talos`` keeps FPR 0 and FNR 0 on the estimate, and fine-tuned
on it did no better, see the README's State estimation) and ``talos-sagittal`` (the paper's Table I). They are
package data: installed with the wheel.
"""

from __future__ import annotations

from pathlib import Path

from robots.errors import InvalidConfigError

PRETRAINED_DIR = Path(__file__).resolve().parent


def pretrained_dir(name: str) -> Path:
    """The directory of the pretrained predictor ``name`` (a robot, or e.g. ``talos-sagittal``)."""
    path = PRETRAINED_DIR / name
    if not (path / "model.json").is_file():
        available = sorted(p.name for p in PRETRAINED_DIR.iterdir() if (p / "model.json").is_file())
        raise InvalidConfigError(
            f"no pretrained predictor {name!r} (shipped: {', '.join(available) or 'none'}); train one with "
            "`safety-monitor train`",
            "robot",
        )
    return path


def default_predictor(robot: str, state: str = "true") -> Path | None:
    """The shipped predictor a run of ``robot`` on ``state`` uses unless told: ``<robot>-estimated``
    on the estimate where one is shipped, else ``<robot>``; None when there is none."""
    names = (f"{robot}-estimated", robot) if state == "estimated" else (robot,)
    for name in names:
        path = PRETRAINED_DIR / name
        if (path / "model.json").is_file():
            return path
    return None

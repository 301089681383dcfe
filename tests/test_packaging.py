"""The wheel: it carries the pretrained predictors as package data, and only the four packages."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robots", "models", "controller", "safety_monitor")
PREDICTOR_FILES = ("model.json", "weights.npz", "report.json", "report.md", "figure.png")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> zipfile.ZipFile:
    """A wheel built from a copy of the sources (the build writes its own folders there)."""
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for package in PACKAGES:
        shutil.copytree(ROOT / package, src / package, ignore=shutil.ignore_patterns("__pycache__"))
    dist = tmp_path_factory.mktemp("dist")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(dist), str(src)],
        check=True,
        capture_output=True,
    )
    (path,) = dist.glob("safety_monitor-*.whl")
    return zipfile.ZipFile(path)


def test_the_wheel_holds_every_pretrained_predictor(wheel: zipfile.ZipFile) -> None:
    names = set(wheel.namelist())
    shipped = sorted(p.name for p in (ROOT / "safety_monitor" / "pretrained").iterdir() if (p / "model.json").is_file())
    assert shipped == ["g1", "talos", "talos-sagittal"]
    for predictor in shipped:
        for file in PREDICTOR_FILES:
            entry = f"safety_monitor/pretrained/{predictor}/{file}"
            assert entry in names, entry
            source = ROOT / "safety_monitor" / "pretrained" / predictor / file
            assert wheel.read(entry) == source.read_bytes(), entry  # the very bytes


def test_the_wheel_installs_only_the_four_packages(wheel: zipfile.ZipFile) -> None:
    top = {name.split("/")[0] for name in wheel.namelist() if not name.split("/")[0].endswith(".dist-info")}
    assert top == set(PACKAGES)
    assert not [n for n in wheel.namelist() if n.startswith("tests/") or "/__pycache__/" in n]

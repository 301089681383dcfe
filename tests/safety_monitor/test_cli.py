from __future__ import annotations

import json

import pytest

from safety_monitor.cli import main


def test_stand_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--robot", "g1", "--duration", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["robot"] == "g1" and out["stood"] is True
    assert out["mass_kg"] > 30


def test_unknown_robot_is_a_clean_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--robot", "asimo"]) == 2
    assert "unknown robot 'asimo'" in capsys.readouterr().err


def test_bad_duration_is_a_clean_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--duration", "-1"]) == 2
    assert "duration_s" in capsys.readouterr().err

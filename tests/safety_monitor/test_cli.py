from __future__ import annotations

import json

import pytest

from safety_monitor.cli import main


def test_stand_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--robot", "g1", "--duration", "2", "--push", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["robot"] == "g1" and out["fell"] is False and out["solver_failures"] == 0
    assert out["mass_kg"] > 30


def test_unknown_robot_is_a_clean_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--robot", "asimo"]) == 2
    assert "unknown robot 'asimo'" in capsys.readouterr().err


def test_bad_duration_is_a_clean_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--duration", "-1"]) == 2
    assert "duration_s" in capsys.readouterr().err


def test_simulate_json_has_the_documented_fields(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["simulate", "--robot", "talos", "--fault", "abrupt", "--force", "50", "--duration", "1.5", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "fell",
        "fault_time_s",
        "fall_time_s",
        "controller_tick_us_p50",
        "controller_tick_us_p99",
        "solver_failures",
    ):
        assert key in out
    assert out["fell"] is False and out["fall_time_s"] is None and out["solver_failures"] == 0


def test_simulate_rejects_a_negative_force(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--fault", "abrupt", "--force", "-5"]) == 2
    assert "force" in capsys.readouterr().err

from __future__ import annotations

import json
from pathlib import Path

import pytest

from safety_monitor.cli import main
from safety_monitor.pretrained import pretrained_dir
from safety_monitor.runtime.predictor_files import load_predictor

SHIPPED = pretrained_dir("talos")


def test_stand_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--robot", "g1", "--duration", "2", "--push", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["robot"] == "g1" and out["fell"] is False and out["solver_failures"] == 0
    assert out["mass_kg"] > 30 and out["push_force_n"] == 20


def test_stands_default_push_is_a_share_of_the_robots_threshold(capsys: pytest.CaptureFixture[str]) -> None:
    """0.3x G1's forward abrupt threshold, not a fixed 100 N (0.95x G1's: its ZMP reached the
    soles' edge, min margin 0.000 m): a push the robot stands with margin to spare."""
    from safety_monitor.data.calibration import threshold_n

    assert main(["stand", "--robot", "g1", "--duration", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["push_force_n"] == pytest.approx(0.3 * threshold_n("g1", "abrupt"), abs=0.05)
    assert out["fell"] is False and out["zmp_margin_min_m"] > 0.02


def test_unknown_robot_is_a_clean_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--robot", "asimo"]) == 2
    assert "unknown robot 'asimo'" in capsys.readouterr().err


def test_bad_duration_is_a_clean_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["stand", "--duration", "-1"]) == 2
    assert "duration_s" in capsys.readouterr().err


def test_simulate_json_has_the_documented_fields(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["simulate", "--robot", "talos", "--fault", "abrupt", "--force", "50", "--duration", "2", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "fell",
        "fault_time_s",
        "fall_time_s",
        "alarm_time_s",
        "predicted_lead_time_s",
        "true_lead_time_s",
        "fallback",
        "fallback_triggered",
        "controller_tick_us_p99",
        "monitor_update_us_p99",
        "solver_failures",
    ):
        assert key in out
    assert out["fell"] is False and out["fall_time_s"] is None and out["solver_failures"] == 0
    # The shipped model watched (the default) and stayed quiet.
    assert out["alarm_time_s"] is None and out["monitor_status"] == "ok" and out["monitor_update_us_p99"] > 0
    assert out["fallback"] == "none" and out["fallback_triggered"] is False


@pytest.mark.parametrize(("force", "alarmed"), [(450.0, True), (100.0, False)])
def test_simulate_on_the_estimate_alarms_in_time_and_stays_quiet(
    capsys: pytest.CaptureFixture[str], force: float, alarmed: bool
) -> None:
    """The issue's bar: on the estimated state a 450 N forward push is alarmed at least 0.2 s
    before the fall, a 100 N one raises no alarm; the estimate's errors are reported."""
    args = ["simulate", "--fault", "abrupt", "--force", str(force), "--state", "estimated", "--json"]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["state"] == "estimated"
    assert out["base_velocity_error_rms_mps"] > 0 and out["com_velocity_error_rms_mps"] > 0
    if alarmed:
        assert out["fell"] is True and out["true_lead_time_s"] >= 0.2
    else:
        assert out["fell"] is False and out["alarm_time_s"] is None and out["monitor_status"] == "ok"
        assert out["base_velocity_error_rms_mps"] <= 0.02 and out["com_velocity_error_rms_mps"] <= 0.02


def test_simulate_intermittent_with_fallback_plot_and_video(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    plot, video = tmp_path / "run.png", tmp_path / "run.mp4"
    args = ["simulate", "--fault", "intermittent", "--force", "450", "--fallback", "crouch", "--seed", "3"]
    assert main([*args, "--plot", str(plot), "--video", str(video), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fault"] == "intermittent" and out["fell"] is True
    assert out["fallback"] == "crouch" and out["fallback_triggered"] is True
    assert out["alarm_time_s"] < out["fall_time_s"]
    assert out["true_lead_time_s"] == pytest.approx(out["fall_time_s"] - out["alarm_time_s"])
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = video.read_bytes()
    assert data[4:8] == b"ftyp" and len(data) > 20_000  # an MP4 with real frames in it
    assert not list(tmp_path.glob("*.part*"))


def test_simulate_with_the_monitor_in_a_worker(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["simulate", "--fault", "abrupt", "--force", "450", "--seed", "2", "--fallback", "crouch", "--json"]
    assert main([*args, "--monitor", "process"]) == 0
    worker = json.loads(capsys.readouterr().out)
    assert main(args) == 0
    thread = json.loads(capsys.readouterr().out)
    assert worker["alarm_time_s"] == thread["alarm_time_s"] and worker["alarm_source"] == "fall-monitor"
    assert worker["fallback_time_s"] > thread["fallback_time_s"]  # one latency later
    assert worker["monitor_degraded"] == {} and worker["fell"] is True


def test_simulate_with_the_capture_point_rule_alarms_no_later(capsys: pytest.CaptureFixture[str]) -> None:
    """A 450 N forward push on Talos: the rule fires one sample (25 ms) before the classifier, the
    alarm says so, in the thread and across the worker's verdict; without the flag the classifier's."""
    args = ["simulate", "--fault", "abrupt", "--force", "450", "--json"]
    assert main(args) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main([*args, "--capture-point-rule"]) == 0
    rule = json.loads(capsys.readouterr().out)
    assert main([*args, "--capture-point-rule", "--monitor", "process"]) == 0
    worker = json.loads(capsys.readouterr().out)
    assert plain["alarm_reason"] == "critical fault" and plain["fell"] is True
    assert rule["alarm_reason"] == worker["alarm_reason"] == "critical fault: capture point"
    assert rule["alarm_time_s"] < plain["alarm_time_s"] and worker["alarm_time_s"] == rule["alarm_time_s"]
    assert rule["fall_time_s"] == plain["fall_time_s"]  # no fallback: the same run, watched


def test_simulate_unknown_body_and_fallback_are_clean_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--fault", "abrupt", "--force", "10", "--body", "tail", "--duration", "2"]) == 2
    assert "no body 'tail'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", "--fault", "abrupt", "--force", "10", "--fallback", "pray"])
    assert exit_.value.code == 2 and "invalid choice: 'pray'" in capsys.readouterr().err
    assert main(["simulate", "--robot", "g1", "--fault", "abrupt", "--force", "10", "--model", str(SHIPPED)]) == 2
    assert "trained for 'talos', not 'g1'" in capsys.readouterr().err


def test_the_cli_offers_every_shipped_fallback() -> None:
    """Each command with --fallback offers exactly the fallbacks make_fallback can build."""
    import argparse

    from controller.fallbacks import make_fallback
    from robots import TALOS
    from safety_monitor.cli import build_parser

    commands = {
        name: sub
        for action in build_parser()._actions
        if isinstance(action, argparse._SubParsersAction)
        for name, sub in action.choices.items()
    }
    offered = {}
    for name, sub in commands.items():
        for action in sub._actions:
            if "--fallback" in action.option_strings:
                offered[name] = set(action.choices or ())
    assert set(offered) == {"simulate", "demo", "fallbacks"}
    shipped = {"recover", "crouch", "step"}
    assert offered["simulate"] == {"none", *shipped}
    assert offered["demo"] == offered["fallbacks"] == shipped
    for name in shipped:
        fallback = make_fallback(name, TALOS)
        assert fallback is not None and fallback.name == name


def test_demo_alarms_before_the_falls_and_never_on_safe_pushes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from safety_monitor.scenarios.demo import DEMO_PUSHES

    plot = tmp_path / "demo.png"
    assert main(["demo", "--plot", str(plot)]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = lines[2 : 2 + len(DEMO_PUSHES)]
    for (fault, severity, azimuth, _), row in zip(DEMO_PUSHES, rows, strict=True):
        cells = row.split()
        assert cells[0] == fault and float(cells[1]) == azimuth
        if severity < 1:
            assert "stood" in row and "not triggered" in row and cells[5] == "-"
        else:
            assert "fell at" in row and float(cells[5]) > 0  # alarmed, then fell without the fallback
            assert float(cells[7]) >= 0.2  # true lead time
    assert plot.stat().st_size > 10_000


def test_the_estimate_gets_the_model_trained_on_it_where_one_is_shipped() -> None:
    from safety_monitor.pretrained import default_predictor

    assert default_predictor("talos") == pretrained_dir("talos")
    assert default_predictor("talos", "estimated") == pretrained_dir("talos")  # it keeps FPR 0 on the estimate
    assert default_predictor("g1", "estimated") == pretrained_dir("g1")  # none trained on it yet
    assert default_predictor("asimo") is None


def test_fallbacks_writes_one_record_per_run_that_adds_up_to_its_summary(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    runs = tmp_path / "runs.jsonl"
    argv = ["fallbacks", "--count", "1", "--fault", "abrupt", "--fallback", "step", "--directions", "omni"]
    assert main([*argv, "--trigger", "onset", "--workers", "1", "--json", "--quiet", "--runs", str(runs)]) == 0
    printed = json.loads(capsys.readouterr().out)
    summary = printed["abrupt"]
    rows = [json.loads(line) for line in runs.read_text().splitlines()]
    calibrated = load_predictor(pretrained_dir("talos")).threshold
    # What was run is in the object: the robot, the model, the trigger; each column's thresholds.
    assert printed["study"]["robot"] == "talos" and printed["study"]["trigger"] == "onset"
    assert printed["study"]["model"] == str(pretrained_dir("talos")) and printed["study"]["count"] == 1
    assert summary["none"]["alarm_thresholds"] == [calibrated] and summary["step"]["alarm_thresholds"] == []
    assert len(rows) == 4 and [r["fallback"] for r in rows] == ["none", "step"] * 2  # 2 pushes, each twice
    assert not list(tmp_path.glob(".*tmp*"))  # written whole, no temporary left
    for none, step in (rows[0:2], rows[2:4]):
        assert none["seed"] == step["seed"] and none["direction_deg"] == step["direction_deg"]
        assert none["would_fall"] == step["would_fall"] == none["fell"]
        assert none["engaged_s"] is None and none["threshold"] == calibrated  # the model's own
        assert none["engaged_by"] is None
        assert step["trigger"] == "onset" and step["engaged_by"] == "onset-trigger"
        assert step["threshold"] is None  # an onset-engaged run runs no monitor
        assert step["engaged_after_onset_s"] == pytest.approx(0.0, abs=2.5e-3)  # within a control tick
    would_fall = [r for r in rows if r["would_fall"]]
    assert [r["severity"] > 1 for r in rows[::2]] == [True, False]  # one would-fall draw, one safe
    assert sum(r["fallback"] == "none" for r in would_fall) == summary["would_fall"]
    assert sum(r["recovered"] for r in would_fall if r["fallback"] == "step") == summary["step"]["recovered"]


def test_fallbacks_with_the_reflex_engages_step_no_later_than_the_monitor_alone(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """``--trigger monitor+reflex``: the same pushes, each step engaged on the first of the
    monitor's alarm and the capture-point reflex's; the runs without a fallback keep the monitor's
    alarms. The default trigger (each fallback's policy) gives step the same."""
    argv = ["fallbacks", "--count", "1", "--fault", "abrupt", "--fallback", "step", "--directions", "omni"]
    argv += ["--workers", "1", "--json", "--quiet"]
    rows = {}
    for trigger in ("monitor", "monitor+reflex", "policy"):
        runs = tmp_path / f"{trigger}.jsonl"
        flag = [] if trigger == "policy" else ["--trigger", trigger]  # policy: the default
        assert main([*argv, *flag, "--runs", str(runs)]) == 0
        capsys.readouterr()
        rows[trigger] = [json.loads(line) for line in runs.read_text().splitlines()]
    # step's own policy is the monitor and the reflex: the same runs, record for record.
    assert rows["policy"] == rows["monitor+reflex"]
    for plain, both in zip(rows["monitor"], rows["monitor+reflex"], strict=True):
        assert plain["seed"] == both["seed"] and plain["fallback"] == both["fallback"]
        if plain["fallback"] == "none":
            assert plain["alarm_s"] == both["alarm_s"] and both["trigger"] == "monitor"
        else:
            assert both["trigger"] == "monitor+reflex"
            if plain["engaged_s"] is not None:
                assert both["engaged_s"] is not None and both["engaged_s"] <= plain["engaged_s"]
    would_fall = next(r for r in rows["monitor+reflex"] if r["fallback"] == "step" and r["would_fall"])
    assert would_fall["engaged_after_onset_s"] < 0.06  # a few ticks after the push
    # Who engaged the step, in each record: the monitor alone, or either of the two.
    for plain, both in zip(rows["monitor"], rows["monitor+reflex"], strict=True):
        assert plain["engaged_by"] in ((None,) if plain["engaged_s"] is None else ("fall-monitor",))
        either = ("fall-monitor", "capture-point-reflex")
        assert both["engaged_by"] in ((None,) if both["engaged_s"] is None else either)


def test_simulate_steps_on_the_reflex_by_default_and_on_the_monitor_with_reflex_off(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """G1's lateral push (tests/safety_monitor/runtime/test_capture_point_reflex.py):
    ``simulate --fallback step`` engages on the reflex and stands; ``--reflex off`` on the monitor,
    too late; the human-readable table says who engaged it."""
    from tests.safety_monitor.runtime.test_capture_point_reflex import LATERAL

    argv = ["simulate", "--robot", "g1", "--fault", "abrupt", "--force", repr(LATERAL.force_n)]
    argv += ["--direction", repr(LATERAL.direction_deg), "--seed", str(LATERAL.seed), "--fallback", "step"]
    results = {}
    for reflex in ("auto", "off"):
        assert main([*argv, "--reflex", reflex, "--json"]) == 0
        results[reflex] = json.loads(capsys.readouterr().out)
    assert results["auto"]["alarm_source"] == "capture-point-reflex" and results["auto"]["recovered"]
    assert results["off"]["alarm_source"] == "fall-monitor" and results["off"]["fell"]
    assert main(argv) == 0
    assert "by capture-point-reflex, engaged at" in capsys.readouterr().out
    # With no monitor the reflex alone engages it, and the table still says so (it had no row).
    assert main([*argv, "--model", "none", "--reflex", "on"]) == 0
    printed = capsys.readouterr().out
    assert "by capture-point-reflex, engaged at" in printed and "monitor alarm" not in printed


def test_the_fallback_table_says_no_impact_as_the_readme_does() -> None:
    """The printed table had "- / -" where the README's tables say "(no impact)"."""
    from safety_monitor.cli import fallback_table

    def runs(mean: float | None) -> dict[str, object]:
        return {
            "recovered": 1,
            "recovery_rate": 1.0,
            "engaged_on_safe": 0,
            "safe_pushes_fallen": 0,
            "impact_torso_speed_mean_mps": mean,
            "impact_torso_speed_max_mps": None if mean is None else 2 * mean,
            "joint_limit_excess_standing_max_rad": None,
        }

    entry = {"would_fall": 1, "alarmed_before_fall": 1, "false_triggers": 0, "safe": 1}
    table = fallback_table({"abrupt": {**entry, "none": runs(3.0), "step": runs(None)}}, ("step",))
    none_row, step_row = table.splitlines()[2:]
    assert "| 3.00 / 6.00 |" in none_row and "| (no impact) |" in step_row


def test_stands_default_push_for_a_robot_of_ones_own_is_100_n() -> None:
    """A spec of the user's own has no measured thresholds: 100 N, not an UnknownRobotError."""
    import dataclasses

    from robots import G1, TALOS
    from safety_monitor.scenarios.stand import stand_push_n

    assert stand_push_n(dataclasses.replace(G1, name="g1-custom")) == 100.0
    assert stand_push_n(G1) == 31.6 and stand_push_n(TALOS) == 88.8


def test_stand_refuses_a_run_that_ends_inside_its_push_and_reports_the_time_it_ran(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``stand --duration 1.52 --push 2000`` stopped 20 ms into the 0.075 s push and printed the
    whole push's force and fell false; a run the runner ends after a fall reported the duration
    asked for, not the time simulated."""
    assert main(["stand", "--duration", "1.52", "--push", "2000", "--json"]) == 2
    assert "ends at 1.575 s" in capsys.readouterr().err
    assert main(["stand", "--duration", "4", "--push", "2000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fell"] is True and out["duration_s"] < 3.0

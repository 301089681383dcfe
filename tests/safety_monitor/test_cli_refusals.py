"""What the CLI refuses before it runs, and a blown-up simulation reported as an error, not a fall."""

from __future__ import annotations

from pathlib import Path

import pytest

from robots import load_spec
from robots.errors import SimulationDivergedError
from safety_monitor.cli import main
from safety_monitor.data.runner import run_pushes
from safety_monitor.data.simulate import make_push


@pytest.mark.parametrize("force", ["1e12", "1e6"])
def test_an_exploding_simulation_is_an_error_not_a_fall(force: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--fault", "abrupt", "--force", force, "--model", "none", "--json"]) == 2
    err = capsys.readouterr()
    assert "blew up" in err.err and err.out == ""  # no result printed


def test_the_runner_raises_naming_the_time_of_the_last_good_state() -> None:
    spec = load_spec("talos")
    with pytest.raises(SimulationDivergedError) as diverged:
        run_pushes(spec, [make_push(spec, "abrupt", 1e12, 1.0)])
    assert diverged.value.field == "force"
    assert "at 1.0" in str(diverged.value)  # not at 0.001 s, where MuJoCo's reset put the clock


@pytest.mark.parametrize(
    ("argv", "message", "field"),
    [
        (["--duration", "0.5"], "outlast the last push", "duration"),
        (["--duration", "inf"], "finite", "duration"),
        (["--duration", "nan"], "finite", "duration"),
        (["--plot", "/nonexistent/run.png"], "does not exist", "--plot"),
        (["--plot", "run.jpg"], "must end in .png", "--plot"),
        (["--video", "/proc/run.mp4"], "not writable", "--video"),
        (["--plot", "/tmp"], "is a folder", "--plot"),
        (["--reflex", "on"], "give a fallback", "reflex"),  # the reflex is a fallback's trigger
    ],
)
def test_simulate_refuses_before_running(
    argv: list[str], message: str, field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", "--fault", "abrupt", "--force", "100", "--model", "none", *argv]) == 2
    err = capsys.readouterr()
    assert message in err.err and field in err.err and err.out == ""


def test_an_error_names_its_field_where_its_text_does_not() -> None:
    from robots.errors import SafetyMonitorError
    from safety_monitor.cli import error_message

    assert error_message(SafetyMonitorError("must be positive", "rate_hz")) == "must be positive (field: rate_hz)"
    assert error_message(SafetyMonitorError("--alarm-fpr: no curve", "alarm_fpr")) == "--alarm-fpr: no curve"
    assert error_message(SafetyMonitorError("no field here")) == "no field here"


@pytest.mark.parametrize("command", ["generate", "fallbacks", "demo"])
def test_workers_zero_is_refused_not_read_as_all_cores(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    extra = {"generate": ["--count", "abrupt=1", "--out", str(tmp_path / "d")], "fallbacks": [], "demo": []}[command]
    with pytest.raises(SystemExit) as exited:
        main([command, "--workers", "0", *extra])
    assert exited.value.code == 2
    assert "--workers" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


def test_a_repeated_count_key_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["generate", "--count", "abrupt=2,abrupt=3", "--out", str(tmp_path / "d")]) == 2
    assert "twice" in capsys.readouterr().err


@pytest.mark.parametrize(("runs", "message"), [("/nonexistent/runs.jsonl", "does not exist"), ("/tmp", "is a folder")])
def test_fallbacks_refuses_a_runs_file_it_could_not_write(
    runs: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["fallbacks", "--count", "1", "--fault", "abrupt", "--runs", runs, "--quiet"]) == 2
    err = capsys.readouterr()
    assert message in err.err and "--runs" in err.err and err.out == ""  # refused before any run

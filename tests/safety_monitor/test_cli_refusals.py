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
        (["--duration", "0.5"], "outlast the last push", "duration_s"),
        (["--duration", "inf"], "finite", "duration_s"),
        (["--duration", "nan"], "finite", "duration_s"),
        (["--plot", "/nonexistent/run.png"], "does not exist", "--plot"),
        (["--plot", "run.jpg"], "must end in .png", "--plot"),
        (["--video", "/proc/run.mp4"], "not writable", "--video"),
        (["--plot", "/tmp"], "is a folder", "--plot"),
        (["--reflex", "on"], "give a fallback", "reflex"),  # the reflex is a fallback's trigger
        # auto adds the reflex beside a monitor only: the library's "alarm-raising plugins" before
        (["--fallback", "step"], "--reflex on", "fallback"),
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
    # A field that an option of another name sets: the option (classifier_epochs told nothing).
    assert error_message(SafetyMonitorError("classifier_epochs must be at least 1", "classifier_epochs")) == (
        "classifier_epochs must be at least 1 (option --epochs)"
    )
    assert error_message(SafetyMonitorError("--epochs must be positive", "classifier_epochs")) == (
        "--epochs must be positive"
    )


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["simulate", "--fault", "abrupt", "--force", "nan", "--model", "none"], "(option --force)"),
        (["simulate", "--fault", "abrupt", "--force", "100", "--duration", "-1", "--model", "none"], "--duration"),
    ],
)
def test_an_error_on_an_option_names_the_option(
    argv: list[str], option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    assert option in capsys.readouterr().err


def test_a_push_too_strong_to_integrate_is_named_with_its_force(capsys: pytest.CaptureFixture[str]) -> None:
    """The norm of a 1e300 N push overflowed: "a push of inf N", after a NumPy warning."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["simulate", "--fault", "abrupt", "--force", "1e300", "--duration", "2", "--model", "none"]) == 2
    err = capsys.readouterr().err
    assert "under a push of 1e+300 N" in err and "inf" not in err


def test_export_refuses_none_for_what_it_is(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", "--model", "none", "--onnx", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "exports a model" in err and "runs the monitor" not in err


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


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (["fallbacks", "--seed", "-1"], "--seed"),  # NumPy's ValueError traceback before
        (["simulate", "--seed", "-1"], "--seed"),
        (["fallbacks", "--count", "0"], "--count"),
    ],
)
def test_a_negative_seed_and_a_zero_count_are_refused_by_argparse(
    args: list[str], option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(args)
    assert exited.value.code == 2 and option in capsys.readouterr().err


def test_an_infinite_max_severity_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    """It was an OverflowError from NumPy's uniform draw."""
    assert main(["fallbacks", "--max-severity", "inf", "--count", "1"]) == 2
    assert "max-severity" in capsys.readouterr().err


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


def test_evaluate_names_two_folders_of_one_name_by_their_paths(
    small_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two data sets in folders of the same name are both reported (by their paths; before, the
    second replaced the first's row); one folder given twice is refused. (The shipped model: the
    small set is not its training set, whose held-out parts carry the split's own names.)"""
    import json
    import shutil

    from safety_monitor.pretrained import pretrained_dir

    trained = pretrained_dir("talos")

    a, b = tmp_path / "a" / "set", tmp_path / "b" / "set"
    shutil.copytree(small_dataset, a)
    shutil.copytree(small_dataset, b)
    assert main(["evaluate", "--model", str(trained), "--data", str(a), "--data", str(b), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert {str(a), str(b)} <= set(report) and report[str(a)] == report[str(b)]
    assert main(["evaluate", "--model", str(trained), "--data", str(a), "--data", str(a)]) == 2
    assert "given twice" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["train", "calibrate", "curve"])
def test_a_model_is_not_written_over_a_file_or_into_a_foreign_folder(
    command: str, trained: Path, small_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--out is checked before any work: a file, or a folder holding a data set, is refused by
    name and left as it was."""
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    given = {
        "train": ["--data", str(small_dataset)],
        "calibrate": ["--model", str(trained), "--data", str(small_dataset)],
        "curve": ["--model", str(trained), "--data", str(small_dataset)],
    }[command]
    for out, message in (
        (a_file, "is a file"),
        (small_dataset, "holds other things than a model"),
        (a_file / "model", "is a file, no folder can be made in it"),  # refused only after the training
    ):
        before = sorted(p.name for p in tmp_path.iterdir())
        assert main([command, *given, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert message in err and "out" in err
        assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert a_file.read_text() == "mine"


def test_thresholds_refuses_before_printing_anything(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["thresholds", "--plot-recorded", str(tmp_path / "no-folder" / "t.png")]) == 2
    err = capsys.readouterr()
    assert "--plot-recorded" in err.err and "does not exist" in err.err and err.out == ""
    assert main(["thresholds", "--link", "no_such_link", "--quiet"]) == 2
    err = capsys.readouterr()
    assert "no_such_link" in err.err and err.out == ""  # no table header before the refusal
    # Two outputs asked for (--python was ignored), a sweep asked for twice (run twice, its rows
    # written twice): refused before any simulation.
    for flags, field in (
        (["--json", "--python"], "python"),
        (["--link", "torso_2_link", "--link", "torso_2_link"], "link"),
        (["--fault", "abrupt", "--fault", "abrupt"], "fault"),
    ):
        assert main(["thresholds", *flags, "--quiet"]) == 2
        err = capsys.readouterr()
        assert "error: " in err.err and err.out == "" and (field in err.err), err.err


def test_a_reader_that_goes_away_is_no_traceback(trained: Path, small_dataset: Path) -> None:
    """`safety-monitor evaluate ... | head`: the pipe closes before the tables are written."""
    import subprocess
    import sys

    command = [sys.executable, "-m", "safety_monitor", "evaluate", "--model", str(trained)]
    command += ["--data", str(small_dataset)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert process.stdout is not None and process.stderr is not None
    process.stdout.close()  # the reader is gone before the first line
    err = process.stderr.read().decode()
    assert process.wait() == 141 and "Traceback" not in err and err == ""


def test_two_sets_that_report_under_one_name_are_refused(
    trained: Path, small_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The model's training set from two folders: both report their held-out split under the
    split's names; the second would replace the first's rows, so evaluate refuses."""
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(small_dataset, copy)
    assert main(["evaluate", "--model", str(trained), "--data", str(small_dataset), "--data", str(copy)]) == 2
    assert "two evaluation sets are named 'abrupt+incipient (test)'" in capsys.readouterr().err


@pytest.mark.parametrize(("flag", "expected"), [([], True), (["--no-sole-release"], False)])
def test_generate_asks_for_the_sole_release_unless_told(
    flag: list[str], expected: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from safety_monitor.data import generate as generate_module

    seen = []

    class StopError(Exception):
        pass

    def fake(request, **kwargs):  # type: ignore[no-untyped-def]
        seen.append(request.protocol().sole_release)
        raise StopError

    monkeypatch.setattr(generate_module, "generate", fake)
    with pytest.raises(StopError):
        main(["generate", "--count", "abrupt=1", "--out", str(tmp_path / "d"), *flag])
    assert seen == [expected]


@pytest.mark.parametrize("flag", ["--lead-filters", "--regressor-members", "--hidden"])
def test_a_fine_tune_refuses_an_architecture(
    flag: str,
    trained: Path,
    small_dataset: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A fine-tune trains the starting model's architecture: asking for another is refused by
    flag before any work, not recorded in a model file that lacks it."""
    out = tmp_path / "tuned"
    command = ["train", "--data", str(small_dataset), "--fine-tune", str(trained), "--out", str(out), flag, "7"]
    err = _refused_before_any_data_is_read(command, capsys, monkeypatch)
    assert flag in err and "fine-tune" in err and not out.exists()


def _refused_before_any_data_is_read(
    command: list[str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> str:
    """``main(command)``'s stderr, after checking it exits 2 without reading a data set."""
    import safety_monitor.data.dataset as dataset_module

    def no_work(*_: object) -> None:
        raise AssertionError("a data set was read before the refusal")

    monkeypatch.setattr(dataset_module, "load_dataset", no_work)
    assert main(command) == 2
    return capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "flag"),
    [
        (["--filters", "7"], "--filters"),
        (["--hidden", "7"], "--hidden"),
        (["--classifier-members", "2"], "--classifier-members"),
        (["--threshold-on-training"], "--threshold-on-training"),
        (["--fine-tune", "elsewhere"], "--classifier-from"),
    ],
)
def test_keeping_a_classifier_refuses_what_would_train_another(
    extra: list[str],
    flag: str,
    trained: Path,
    small_dataset: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """``--classifier-from`` keeps that model's classifier and threshold: a classifier width,
    member count or threshold rule, or a fine-tune beside it, is refused by flag before any work."""
    out = tmp_path / "kept"
    command = ["train", "--data", str(small_dataset), "--classifier-from", str(trained), "--out", str(out), *extra]
    err = _refused_before_any_data_is_read(command, capsys, monkeypatch)
    assert flag in err and not out.exists()


def test_train_never_writes_over_the_model_it_starts_from(
    trained: Path,
    small_dataset: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """--out the starting model's own directory replaced it (rc 0): calibrate refused as much."""
    import shutil

    start = tmp_path / "start"
    shutil.copytree(trained, start)
    before = (start / "weights.npz").read_bytes()
    for flag in ("--fine-tune", "--classifier-from"):
        command = ["train", "--data", str(small_dataset), flag, str(start), "--out", str(start / ".." / "start")]
        err = _refused_before_any_data_is_read(command, capsys, monkeypatch)
        assert f"the {flag} model's own directory" in err and (start / "weights.npz").read_bytes() == before


def test_a_kept_classifier_is_not_tested_on_what_it_was_trained_or_calibrated_on(
    trained: Path, small_dataset: Path
) -> None:
    """Beside --classifier-from, a test set that the kept classifier was trained on (or
    calibrated on) would report its alarm on data it has seen: refused by name."""
    from robots.errors import SafetyMonitorError
    from safety_monitor.cli import _refuse_kept_classifiers_sets
    from safety_monitor.data.dataset import load_dataset
    from safety_monitor.runtime.predictor_files import load_predictor

    with pytest.raises(SafetyMonitorError) as err:
        _refuse_kept_classifiers_sets(load_predictor(trained), [("mine", load_dataset(small_dataset))])
    assert err.value.field == "test" and "mine" in str(err.value)


def test_generate_under_a_file_is_refused_by_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A NotADirectoryError traceback before."""
    a_file = tmp_path / "afile"
    a_file.write_text("mine")
    assert main(["generate", "--robot", "talos", "--count", "abrupt=1", "--out", str(a_file / "x"), "--quiet"]) == 2
    assert "cannot make the data set's folders" in capsys.readouterr().err
    assert a_file.read_text() == "mine"


def test_plot_recorded_refuses_the_simulation_options_it_would_ignore(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--tolerance 5 and --link foo were refused without --plot-recorded and silently ignored with it."""
    plot = tmp_path / "thresholds.png"
    for extra in (["--tolerance", "5"], ["--link", "foo"], ["--state", "estimated"], ["--json"]):
        assert main(["thresholds", "--robot", "talos", "--plot-recorded", str(plot), *extra]) == 2
        assert "has no use with it" in capsys.readouterr().err
    assert not plot.exists()


def test_a_video_without_an_offscreen_context_is_refused_before_the_run(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Found by the video's renderer after the whole simulation before (47 s of a default run),
    with advice to set the very MUJOCO_GL that had failed."""
    import mujoco

    import safety_monitor.scenarios.scenario as scenario

    def no_context(*args: object, **kwargs: object) -> None:
        raise mujoco.FatalError("an OpenGL platform library has not been loaded into this process")

    def not_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("the simulation ran")

    monkeypatch.setattr(mujoco, "Renderer", no_context)
    monkeypatch.setattr(scenario, "run_scenario", not_run)
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    video = tmp_path / "run.mp4"
    argv = ["simulate", "--fault", "abrupt", "--force", "100", "--model", "none", "--video", str(video)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "cannot render offscreen" in err and "with MUJOCO_GL=osmesa" in err and "try MUJOCO_GL=egl" in err
    assert "or MUJOCO_GL=osmesa" not in err and not video.exists()

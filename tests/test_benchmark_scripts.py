"""The benchmark scripts start, and bad options end them with one line naming what is wrong
(not a traceback): each is run for ``--help`` in one interpreter, the few bad options in their own."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(
    p.name
    for p in BENCHMARKS.glob("*.py")
    if p.name not in ("checkout_run.py", "script_errors.py", "steady.py", "study_runs.py")
)

_HELP_ALL = """
import contextlib, io, runpy, sys
for name in sys.argv[1:]:
    sys.argv = [name, "--help"]
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            runpy.run_path(name, run_name="__main__")
    except SystemExit as exit:
        assert exit.code in (0, None), (name, exit.code)
        assert "usage:" in out.getvalue(), name
    else:
        raise AssertionError(f"{name} --help did not exit")
"""


def test_every_benchmark_script_starts_and_prints_its_usage() -> None:
    done = subprocess.run(
        [sys.executable, "-c", _HELP_ALL, *SCRIPTS], cwd=BENCHMARKS, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.parametrize(
    ("args", "text"),
    [
        (["host_noise.py", "--count", "0"], "must be at least 1"),
        (["estimation_errors.py", "--robot", "nao", "--count", "1"], "error (robot): unknown robot 'nao'"),
        # A negative seed ended in NumPy's traceback; a missing older checkout in a FileNotFoundError.
        (["soak.py", "--minutes", "0.01", "--seed", "-1"], "--seed: must be at least 0"),
        (["monitor_compare.py", "--before", "/nonexistent"], "is not a checkout of this project"),
        (["loop_compare.py", "--before", "/nonexistent"], "is not a checkout of this project"),
        # The other monitor's options were taken and ignored (a process run labelled spread).
        (["monitor_tick.py", "--monitor", "process", "--spread"], "--spread is the in-thread monitor's"),
        (["monitor_tick.py", "--worker-poll", "0.001"], "--worker-poll is ProcessMonitor's"),
        (["monitor_compare.py", "--before", "..", "--process", "--spread"], "--spread is the in-thread monitor's"),
        # Fewer ticks than the warm-up left: an empty array's percentile was a traceback.
        (["controller_tick.py", "--seconds", "0.01"], "too short a run"),
        # NumPy's "high - low < 0" traceback; a solver name that failed in the child process.
        (["soak.py", "--minutes", "0.01", "--push-min", "0.9", "--push-max", "0.1"], "is over --push-max"),
        (["loop_compare.py", "--before", "..", "--solver", "foo"], "invalid choice: 'foo'"),
        # An aim under the matrix products' own time was printed as met.
        (["host_noise.py", "--count", "10", "--work-us", "1"], "under the workload's fixed part"),
    ],
)
def test_a_bad_option_ends_a_script_with_one_line(args: list[str], text: str) -> None:
    done = subprocess.run([sys.executable, *args], cwd=BENCHMARKS, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert text in done.stderr and "Traceback" not in done.stderr


def test_a_runs_file_with_a_bad_line_is_refused_by_its_line(tmp_path: Path) -> None:
    """step_capture_region read a malformed line as a JSONDecodeError traceback, a folder as no file."""
    import json

    runs = tmp_path / "runs.jsonl"
    record = {"robot": "talos", "fault": "abrupt", "force_n": 300.0, "direction_deg": 90.0, "body": "torso_2_link"}
    record |= {"seed": 1, "fallback": "step", "would_fall": True, "fell": False, "recovered": True}
    runs.write_text(f"{json.dumps(record)}\nnot json\n")
    partial = tmp_path / "partial.jsonl"
    partial.write_text('{"robot": "talos", "fault": "abrupt"}\n')  # a KeyError traceback on direction_deg
    for path, text in (
        (runs, "runs.jsonl:2 is no JSON"),
        (tmp_path, "is a folder"),
        (partial, "partial.jsonl:1 lacks force_n, direction_deg"),
    ):
        done = subprocess.run(
            [sys.executable, "step_capture_region.py", str(path)], cwd=BENCHMARKS, capture_output=True, text=True
        )
        assert done.returncode == 2 and text in done.stderr and "Traceback" not in done.stderr


def test_two_studies_of_one_draw_are_compared_push_by_push(tmp_path: Path) -> None:
    """compare_runs pairs the runs by push: an outcome that changed is listed, the counts are the
    files' own, and files of different draws are refused by name."""
    import json

    def run(seed: int, would_fall: bool, recovered: bool, fall_s: float | None) -> dict[str, object]:
        return {
            "robot": "g1", "fault": "abrupt", "force_n": 200.0 + seed, "direction_deg": 90.0, "body": "torso_link",
            "seed": seed, "severity": 1.5 if would_fall else 0.5, "fallback": "step", "would_fall": would_fall,
            "recovered": recovered, "fell": not recovered, "fall_s": fall_s, "impact_torso_speed_mps": None,
            "engaged_s": 1.5, "joint_limit_excess_rad": 0.0,
        }  # fmt: skip

    before, after, other = (tmp_path / f"{n}.jsonl" for n in ("before", "after", "other"))
    before.write_text("\n".join(json.dumps(r) for r in (run(1, True, True, None), run(2, True, False, 2.5))))
    after.write_text("\n".join(json.dumps(r) for r in (run(1, True, False, 2.9), run(2, True, False, 2.5))))
    other.write_text(json.dumps(run(3, True, True, None)))
    done = subprocess.run(
        [sys.executable, "compare_runs.py", str(before), str(after)], cwd=BENCHMARKS, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert "before step: recovered 1 of 2" in done.stdout and "after  step: recovered 0 of 2" in done.stdout
    assert "the same outcome in 1 of 2 runs, 1 of them with the same figures" in done.stdout
    assert "201.0 N at 90.0 deg (1.50x, would fall, seed 1): recovered -> fell" in done.stdout
    done = subprocess.run(
        [sys.executable, "compare_runs.py", str(before), str(other)], cwd=BENCHMARKS, capture_output=True, text=True
    )
    assert done.returncode == 2 and "error (runs): the files are not of the same draw" in done.stderr


def test_the_sole_release_cost_runs_both_sides() -> None:
    """It refused every run: the side without the plugin has no on_tick to time, and the
    warm-up's check took the empty list for too short a run."""
    done = subprocess.run(
        [sys.executable, "sole_release_cost.py", "--rounds", "1", "--seconds", "1.2"],
        cwd=BENCHMARKS,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "| ratio |" in done.stdout and "| SoleRelease.on_tick alone |" in done.stdout

"""The benchmark scripts start, and bad options end them with one line naming what is wrong
(not a traceback): each is run for ``--help`` in one interpreter, the few bad options in their own."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("*.py") if p.name not in ("checkout_run.py", "script_errors.py"))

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
    ],
)
def test_a_bad_option_ends_a_script_with_one_line(args: list[str], text: str) -> None:
    done = subprocess.run([sys.executable, *args], cwd=BENCHMARKS, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert text in done.stderr and "Traceback" not in done.stderr


def test_a_runs_file_with_a_bad_line_is_refused_by_its_line(tmp_path: Path) -> None:
    """step_capture_region read a malformed line as a JSONDecodeError traceback, a folder as no file."""
    runs = tmp_path / "runs.jsonl"
    runs.write_text('{"robot": "talos"}\nnot json\n')
    for path, text in ((runs, "runs.jsonl:2 is no JSON"), (tmp_path, "is a folder")):
        done = subprocess.run(
            [sys.executable, "step_capture_region.py", str(path)], cwd=BENCHMARKS, capture_output=True, text=True
        )
        assert done.returncode == 2 and text in done.stderr and "Traceback" not in done.stderr

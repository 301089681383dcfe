"""Run Python in another checkout: a fresh process whose imports come from that checkout.

Shared by the side-by-side benchmarks (``monitor_compare.py``, ``loop_compare.py``), which run
the same measurement with an older checkout's code and this one's, alternating.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def run_in_checkout(checkout: Path, args: list[str]) -> str:
    """``python ARGS`` with ``checkout`` as working directory and first on the import path, one
    BLAS thread (as the loop runs); returns its standard output, raises if it fails."""
    env = {**os.environ, "PYTHONPATH": str(checkout), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, *args], cwd=checkout, env=env, capture_output=True, text=True)
    if done.returncode != 0:  # its own message, not only "returned non-zero exit status"
        tail = "\n".join(done.stderr.strip().splitlines()[-8:])
        raise SystemExit(f"in {checkout}: python {' '.join(args[:1])} ... failed ({done.returncode}):\n{tail}")
    return done.stdout

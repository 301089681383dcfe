"""Files written whole or not at all: a temporary file beside the target, then one rename.

A reader sees the old file or the new one, never part of either; a write that fails (a full
disk, an exception while the file is produced) leaves the target as it was and no temporary
behind. The temporary is synced to the disk before the rename and the folder after it, so a
power cut too leaves the old file or the new one (a zeroed request.json stopped a resume). The
temporary's name, ``.NAME.tmp-PID``, is hidden and tells which process left it
(:mod:`safety_monitor.data.generate` sweeps a killed run's away on resume).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def temporary_path(path: Path) -> Path:
    """Where ``path``'s content is written before the rename."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def is_temporary_name(name: str) -> bool:
    """Whether a file name is one of :func:`temporary_path`'s (a write under way, or one a killed
    process left)."""
    stem, _, pid = name.rpartition(".tmp-")
    return name.startswith(".") and bool(stem) and pid.isdigit()


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yields the temporary path to write ``path``'s content to; leaving the block normally
    renames it over ``path`` (atomic on one file system), an exception removes it."""
    tmp = temporary_path(path)
    try:
        yield tmp
        fsync_path(tmp)  # its bytes on the disk before the name points at them (a power cut: old or new)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_path(path.parent)  # the rename itself


def fsync_path(path: Path) -> None:
    """fsync a file or a folder (a folder: where the platform lets one be opened; not on Windows)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # a file system without fsync for folders
    finally:
        os.close(fd)


def write_atomic_bytes(path: Path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` whole, or leave ``path`` as it was."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(payload)

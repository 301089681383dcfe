"""Files written whole or not at all (safety_monitor.atomic_write)."""

from __future__ import annotations

from pathlib import Path

import pytest

from safety_monitor.atomic_write import atomic_path, temporary_path, write_atomic_bytes


def test_write_replaces_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "info.json"
    target.write_bytes(b"old")
    write_atomic_bytes(target, b"new")
    assert target.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["info.json"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "shard-00000.parquet"
    target.write_bytes(b"whole old shard")
    with pytest.raises(RuntimeError, match="disk full"), atomic_path(target) as tmp:
        tmp.write_bytes(b"half a new")
        raise RuntimeError("disk full")
    assert target.read_bytes() == b"whole old shard"
    assert not temporary_path(target).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shard-00000.parquet"]


def test_a_failed_first_write_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "model.json"
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_bytes(b"{")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_the_temporary_is_hidden_and_names_the_process(tmp_path: Path) -> None:
    name = temporary_path(tmp_path / "episodes.jsonl").name
    assert name.startswith(".episodes.jsonl.tmp-") and name.rsplit("-", 1)[1].isdigit()


def test_a_temporary_is_told_by_its_name() -> None:
    from safety_monitor.atomic_write import is_temporary_name, temporary_path

    assert is_temporary_name(temporary_path(Path("model.json")).name)
    assert not any(is_temporary_name(n) for n in ("model.json", ".hidden", ".x.tmp-", "x.tmp-12"))

"""Atomic artifact writes: all or nothing, nothing left behind, and the mode the umask gives."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pandas as pd
import pytest

from capreq.io import atomic_path, read_json, write_bytes_atomic, write_json, write_parquet


@pytest.fixture()
def umask_022() -> Iterator[None]:
    """Run with the usual umask, whatever the test runner's is."""
    previous = os.umask(0o022)
    try:
        yield
    finally:
        os.umask(previous)


def mode(path: Path) -> int:
    """The permission bits of a file."""
    return stat.S_IMODE(path.stat().st_mode)


def test_artifacts_get_the_mode_the_umask_gives(tmp_path: Path, umask_022: None) -> None:
    written = [
        write_bytes_atomic(tmp_path / "a.bin", b"x"),
        write_json({"a": 1}, tmp_path / "sub" / "a.json"),
        write_parquet(pd.DataFrame({"a": [1]}), tmp_path / "a.parquet"),
    ]
    assert [oct(mode(p)) for p in written] == [oct(0o644)] * 3
    os.umask(0o077)
    assert mode(write_bytes_atomic(tmp_path / "private.bin", b"x")) == 0o600


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path: Path) -> None:
    target = write_json({"good": True}, tmp_path / "report.json")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half a file")
        raise RuntimeError("crash while writing")
    assert read_json(target) == {"good": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]


def test_temp_files_are_unique_and_hidden_beside_the_target(tmp_path: Path) -> None:
    target = tmp_path / "trials.parquet"
    with atomic_path(target, ".parquet") as first, atomic_path(target, ".parquet") as second:
        assert first != second and first.parent == second.parent == tmp_path
        assert first.name.startswith(".trials.parquet.") and first.name.endswith(".parquet.tmp")
        first.write_bytes(b"1")
        second.write_bytes(b"2")
    assert target.read_bytes() == b"1"  # the outer block finished last
    assert [p.name for p in tmp_path.iterdir()] == ["trials.parquet"]

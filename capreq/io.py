"""Atomic artifact I/O: write to a temp file in the same folder, then rename over the target."""

from __future__ import annotations

import hashlib
import json
import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd

from capreq.errors import DataError


@contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temp path beside `path`; on success rename it onto `path`, on error remove it.

    The file gets the mode the umask gives (0644 under umask 022), like any file the user creates:
    other users of the machine may read the artifacts.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_file_beside(target, suffix)
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _new_file_beside(target: Path, suffix: str) -> Path:
    """Create an empty, uniquely named hidden file next to `target` (mode 0666 minus the umask)."""
    while True:
        candidate = target.with_name(f".{target.name}.{secrets.token_hex(6)}{suffix}.tmp")
        try:
            # O_EXCL: never an existing file; 0o666: the kernel applies the umask (mkstemp forces 0600)
            os.close(os.open(candidate, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
        except FileExistsError:
            continue
        return candidate


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write bytes atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_with(path: str | os.PathLike[str], writer: Callable[[IO[bytes]], Any]) -> Path:
    """Call `writer(binary_file)` on a temp file, then rename it onto `path`."""
    with atomic_path(path) as tmp, tmp.open("wb") as handle:
        writer(handle)
    return Path(path)


def write_parquet(df: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write a DataFrame to Parquet atomically (never half a file)."""
    with atomic_path(path, ".parquet") as tmp:
        df.to_parquet(tmp, index=False)
    return Path(path)


def read_parquet(path: str | os.PathLike[str], columns: list[str] | None = None) -> pd.DataFrame:
    """Read a Parquet artifact, naming the file and the missing columns on failure."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: artifact not found")
    df = pd.read_parquet(path)
    if columns:
        missing = [c for c in columns if c not in df.columns]
        if missing:
            raise DataError(f"{path}: missing column(s) {missing}")
    return df


def write_json(obj: Any, path: str | os.PathLike[str]) -> Path:
    """Write JSON atomically, sorted and indented so digests are stable."""
    text = json.dumps(obj, indent=2, sort_keys=True, default=_json_default)
    return write_bytes_atomic(path, (text + "\n").encode())


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON artifact."""
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: artifact not found")
    return json.loads(path.read_text())


def file_digest(path: str | os.PathLike[str]) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def object_digest(obj: Any) -> str:
    """SHA-256 hex digest of an object's canonical JSON form."""
    text = json.dumps(obj, sort_keys=True, default=_json_default, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _json_default(value: Any) -> Any:
    """Make numpy scalars/arrays and paths JSON-serialisable."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")

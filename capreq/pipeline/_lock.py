"""One writer per experiment folder at a time: an advisory lock file, `.capreq.lock`.

The lock is `flock` on the file, so the kernel drops it when its holder dies (also by kill -9): a lock
file left behind by a dead run is simply taken over. The file holds the holder's PID and command,
for the error the second writer prints. Within one process the lock is re-entrant (`capreq run` takes
it before Prefect starts, the flow again inside). Every command that writes into an experiment folder
takes it: run, casestudy, simulate, import-trials, propose, calibrate.
"""

from __future__ import annotations

import fcntl
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from capreq.artifacts import LOCK_FILE
from capreq.errors import ExperimentBusyError

_held: dict[Path, list[int]] = {}  # lock path -> [fd, depth]


@contextmanager
def experiment_lock(exp_dir: str | Path) -> Iterator[Path]:
    """Hold the experiment folder's lock for the block; ExperimentBusyError naming the holder's PID.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     with experiment_lock(tmp) as path, experiment_lock(tmp):
    ...         path.name
    '.capreq.lock'
    """
    path = (Path(exp_dir) / LOCK_FILE).resolve()
    if path in _held:
        _held[path][1] += 1
    else:
        _held[path] = [_acquire(path), 1]
    try:
        yield path
    finally:
        _held[path][1] -= 1
        if _held[path][1] == 0:
            fd = _held.pop(path)[0]
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)


def _acquire(path: Path) -> int:
    """Open and flock the lock file without waiting; write this process's PID into it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = Path(path).read_text(errors="replace").strip() or "unknown pid"
        os.close(fd)
        raise ExperimentBusyError(
            f"{path.parent} is in use by another capreq run ({holder}); wait for it to finish "
            f"or stop it, then run again"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, f"pid {os.getpid()}: {' '.join(sys.argv)[:200]}\n".encode())
    return fd

"""A controlled background load for timed benchmarks: N CPU-burning processes for the run, then none.

A time limit is only kept when the solver's own clock notices the machine is busy, and an idle
machine never shows whether it does. `background_load(n)` starts `n` child processes that spin on the
CPU until the block ends, so a benchmark can be recorded at a known extra load (2 and 4 on the two
cores of the project's machine) beside its idle run. Only the processes it started are stopped, by
their own handles, also when the block raises.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

# A bare busy loop: no imports, so each child costs its interpreter's start and nothing else.
BURN = "while True:\n    pass\n"
STOP_SECONDS = 5.0  # how long a child may take to end after terminate() before it is killed


@contextmanager
def background_load(n: int) -> Iterator[list[subprocess.Popen[bytes]]]:
    """Run the block with `n` CPU-burning child processes beside it (none for n = 0).

    Parameters
    ----------
    n : int
        How many processes to start; each keeps one core busy.

    Yields
    ------
    list of subprocess.Popen
        The running children (empty for n = 0), stopped and reaped when the block ends.

    Raises
    ------
    ValueError
        For a negative `n`.

    Examples
    --------
    >>> with background_load(1) as burners:
    ...     [p.poll() is None for p in burners]
    [True]
    >>> [p.poll() is None for p in burners]
    [False]
    """
    if n < 0:
        raise ValueError(f"background load must be 0 or more processes, got {n}")
    burners: list[subprocess.Popen[bytes]] = []
    try:
        for _ in range(n):
            burners.append(
                subprocess.Popen(
                    [sys.executable, "-c", BURN],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        yield burners
    finally:
        _stop(burners)


def _stop(burners: list[subprocess.Popen[bytes]]) -> None:
    """Terminate the children this module started, kill those that do not end, reap them all."""
    for p in burners:
        if p.poll() is None:
            p.terminate()
    for p in burners:
        try:
            p.wait(timeout=STOP_SECONDS)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()

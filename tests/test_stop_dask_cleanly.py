"""Ctrl-C kills a run's worker processes but not multiprocessing's resource tracker.

Killed, the tracker is relaunched empty, and every Dask worker that then exits prints a
`resource_tracker` KeyError traceback (the Dask runner's Ctrl-C was not as clean as the threads
runner's); left alone, it ends by itself with the run.
"""

from __future__ import annotations

import subprocess
import sys

from tests.helpers import REPO

SCRIPT = """
import signal, subprocess, sys, time
from multiprocessing import resource_tracker
from capreq.pipeline import process_running
from capreq.pipeline._signals import kill_children

resource_tracker.ensure_running()
tracker = resource_tracker._resource_tracker._pid
worker = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
time.sleep(0.2)
killed = kill_children(signal.SIGKILL)
worker.wait(timeout=10)
print(worker.pid in killed, tracker in killed, process_running(tracker))
"""


def test_kill_children_spares_the_resource_tracker() -> None:
    run = subprocess.run([sys.executable, "-c", SCRIPT], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["True", "False", "True"], run.stdout + run.stderr

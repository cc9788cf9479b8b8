"""The command line starts light: the library, pandas and Prefect load when a command runs."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["capreq.cli", "flows.cli", "flows.app"])
def test_building_the_command_line_loads_no_heavy_stack(module: str) -> None:
    heavy = ("pandas", "numpy", "scipy", "prefect", "rerun", "matplotlib", "cvxpy", "pulp")
    code = f"import sys, {module}; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_every_command_is_registered() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "flows.cli", "--help"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    for command in (
        "run",
        "serve",
        "simulate",
        "calibrate",
        "casestudy",
        "import-trials",
        "evaluate",
        "allocate",
        "view",
        "figures",
        "bench",
    ):
        assert f" {command} " in done.stdout, command

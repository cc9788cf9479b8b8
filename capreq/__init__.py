"""capreq: learn agent capabilities and task requirements from trials, then allocate with them."""

from __future__ import annotations

import os
import sys
from importlib import import_module
from typing import Any

__version__ = "0.1.0"

# Public names resolved lazily: `import capreq` stays cheap, and the solver stacks (cvxpy, pulp)
# load only when used, in the safe order (see capreq.allocate._pulp).
_EXPORTS = {
    "CapabilityModel": "capreq.model",
    "TeamSpace": "capreq.space",
    "CapabilityLearner": "capreq.learn",
    "ActiveSampler": "capreq.learn",
    "fit_with_negatives": "capreq.learn",
    "AllocationProblem": "capreq.allocate",
    "AllocationResult": "capreq.allocate",
    "solve_allocation": "capreq.allocate",
    "check_plan": "capreq.allocate",
    "ExperimentConfig": "capreq.config",
    "load_config": "capreq.config",
    "example_config": "capreq.config",
    "SolverStatus": "capreq.status",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def _reset_highs_after_fork() -> None:
    """Give a forked child its own HiGHS thread pool, if this process loaded highspy.

    HiGHS's global task scheduler does not survive fork: a child that solves a MIP after its parent
    did spins in it forever (a process pool forked after a solve, mutmut's runs). Resetting it in
    the child costs nothing and highspy is never imported here for it.
    """
    highspy = sys.modules.get("highspy")
    if highspy is not None:
        highspy.Highs.resetGlobalScheduler(True)


os.register_at_fork(after_in_child=_reset_highs_after_fork)


def __getattr__(name: str) -> Any:
    """Import a public name on first use."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'capreq' has no attribute {name!r}")
    return getattr(import_module(module), name)

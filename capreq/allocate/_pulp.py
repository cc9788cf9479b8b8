"""Import helpers that keep the solver stacks in a safe order."""

from __future__ import annotations

import contextlib
from types import ModuleType


def import_pulp() -> ModuleType:
    """Import pulp, loading cvxpy first: pulp before cvxpy makes cvxpy's OSQP segfault."""
    with contextlib.suppress(ImportError):  # cvxpy is optional for allocation-only use
        import cvxpy  # noqa: F401
    import pulp

    return pulp

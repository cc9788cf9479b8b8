"""Small known-answer allocation problems the allocation tests share."""

from __future__ import annotations

import numpy as np

from capreq.allocate import AllocationProblem, available_solvers

SOLVERS = available_solvers()


def line_problem(
    places: list,
    need: list[float],
    fleet: list[int],
    speed: list[float],
    per_m: list[float],
    stay: float = 5.0,
    limit: float = 1e3,
    cap: int | None = None,
    capability: np.ndarray | None = None,
    **kw,
) -> AllocationProblem:
    """Tasks at `places` (m on a line, or (x, y)), the depot at 0; each agent holds 1 of one capability."""
    nodes = np.array([*places, 0.0, 0.0], dtype=object)
    nodes = np.array(
        [np.broadcast_to(np.asarray(p, float), (2,)) if np.ndim(p) else (float(p), 0.0) for p in nodes]
    )
    dist = np.linalg.norm(nodes[:, None] - nodes[None, :], axis=-1)
    n_types = len(fleet)
    cap_row = np.ones((1, n_types)) if capability is None else capability
    return AllocationProblem(
        capabilities=cap_row,
        requirements=np.array([need], float),
        fleet=np.array(fleet),
        travel_time=dist[None] / np.array(speed)[:, None, None],
        task_time=np.full((n_types, len(places)), stay),
        travel_energy=dist[None] * np.array(per_m)[:, None, None],
        energy_limit=np.full(n_types, limit),
        max_team_size=cap,
        **kw,
    )

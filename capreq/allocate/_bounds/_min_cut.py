"""Exact separation of the type-flow's connectivity cuts, by one maximum flow per type and task.

Every agent of type k that visits task t comes from s, so for every set S of tasks holding t the
type's flow into S is at least t's visits by type k. The most violated such set for a given (k, t)
is a minimum s-t cut of the LP's flow of type k: when the maximum flow from s to t falls short of
t's visits, the tasks on t's side of the cut form S. This finds every violated set, also where the
support is connected (which the island test does not see).
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

SCALE = 1e6  # flows are rounded down to multiples of 1 / SCALE for the integer maximum flow
SHORT = 1e-4  # a cut is reported when the maximum flow falls this far short of the visits


def violated_sets(
    arcs: np.ndarray, flow: np.ndarray, visits: np.ndarray, start: int, n_nodes: int
) -> list[tuple[int, int, np.ndarray]]:
    """(type, sink task, tasks of S) for violated cuts, at most one per type and sink.

    A sink inside a set already cut for its type is not tried again this round (its set is much
    the same; the next LP round shows whether it still falls short).

    Parameters
    ----------
    arcs : (A, 3) int
        (type, from, to) of each flow column.
    flow : (A,) float
        The LP's flow on them.
    visits : (K, M) float
        Visits of each task by each type in the LP's team choice.
    start : int
        The node s; tasks are the nodes 0 .. M-1.
    n_nodes : int
        Number of nodes (tasks, s and u).

    Examples
    --------
    Flow 1 circles between tasks 0 and 1, each visited once, and nothing leaves s (node 2):

    >>> arcs = np.array([[0, 0, 1], [0, 1, 0], [0, 2, 0]])
    >>> [(k, t, s.tolist()) for k, t, s in violated_sets(arcs, np.array([1.0, 1.0, 0.0]),
    ...                                                  np.array([[1.0, 1.0]]), 2, 4)]
    [(0, 0, [0, 1])]
    """
    m = visits.shape[1]
    found = []
    for k in range(visits.shape[0]):
        mine = (arcs[:, 0] == k) & (flow > 1.0 / SCALE)
        if not mine.any():
            continue
        cap = np.floor(flow[mine] * SCALE).astype(np.int32)
        graph = sparse.csr_matrix((cap, (arcs[mine, 1], arcs[mine, 2])), shape=(n_nodes, n_nodes))
        graph.sum_duplicates()
        covered = ~_downstream_of_cycles(graph, m)  # the rest get all their flow from s
        for t in np.flatnonzero(visits[k] > SHORT):
            if covered[t]:
                continue
            result = csgraph.maximum_flow(graph, start, int(t))
            if result.flow_value / SCALE >= visits[k, t] - SHORT:
                continue
            side = _sink_side(graph, result.flow, start, n_nodes)[:m]
            covered |= side
            found.append((k, int(t), np.flatnonzero(side)))
    return found


def islands(
    arcs: np.ndarray, flow: np.ndarray, visits: np.ndarray, serves: np.ndarray, m: int
) -> list[tuple[int, int, np.ndarray]]:
    """(type, busiest task, tasks of S) for sets of tasks the support joins only among themselves.

    Per type, a weakly connected set of tasks in the support of the flow among tasks gets only what
    enters it from outside; where that falls short of its busiest task's visits, it is violated.
    """
    found = []
    for k in range(visits.shape[0]):
        inner = (arcs[:, 0] == k) & (arcs[:, 1] < m) & (arcs[:, 2] < m) & (flow > 1.0 / SCALE)
        graph = sparse.coo_matrix((np.ones(int(inner.sum())), (arcs[inner, 1], arcs[inner, 2])), shape=(m, m))
        _, label = csgraph.connected_components(graph, directed=True, connection="weak")
        for part in np.unique(label[serves[k]]):
            members = np.flatnonzero((label == part) & serves[k])
            inside = np.zeros(int(arcs[:, 1:].max()) + 1, bool)
            inside[members] = True
            entering = (arcs[:, 0] == k) & ~inside[arcs[:, 1]] & inside[arcs[:, 2]]
            busiest = int(members[np.argmax(visits[k, members])])
            if flow[entering].sum() < visits[k, busiest] - SHORT:
                found.append((k, busiest, members))
    return found


def _downstream_of_cycles(graph: sparse.csr_matrix, m: int) -> np.ndarray:
    """(M,) bool: tasks on a cycle of the flow's support or reachable from one.

    Every other task has only acyclic flow above it, all of which starts at s (flow is conserved at
    tasks), so its maximum flow from s is its inflow, its visits: no cut there is violated.
    """
    tasks = graph[:m, :m]
    n_parts, label = csgraph.connected_components(tasks, directed=True, connection="strong")
    size = np.bincount(label, minlength=n_parts)
    cyclic = size[label] > 1
    if not cyclic.any():
        return cyclic
    order = csgraph.breadth_first_order(_with_root(tasks, cyclic), m, return_predecessors=False)
    reach = np.zeros(m + 1, bool)
    reach[order] = True
    return reach[:m]


def _with_root(tasks: sparse.csr_matrix, roots: np.ndarray) -> sparse.csr_matrix:
    """The task graph with one more node (index M) that has an arc to every root."""
    m = tasks.shape[0]
    grown = sparse.lil_matrix((m + 1, m + 1), dtype=np.int32)
    grown[:m, :m] = tasks
    grown[m, np.flatnonzero(roots)] = 1
    return grown.tocsr()


def _sink_side(graph: sparse.csr_matrix, flow: sparse.csr_matrix, start: int, n_nodes: int) -> np.ndarray:
    """(N,) bool: nodes not reachable from s in the residual graph of a maximum flow."""
    residual = (graph - flow).tocsr()  # flow holds -f on reversed arcs: their residual is f
    residual.data = (residual.data > 0).astype(np.int32)
    residual.eliminate_zeros()
    order = csgraph.breadth_first_order(residual, start, directed=True, return_predecessors=False)
    side = np.ones(n_nodes, bool)
    side[order] = False
    return side

"""Dominant single-agent routes by labelling: the relaxation's columns without listing every order.

The route relaxation (_makespan_sweep) ignores synchronisation, so of all orders of the same
tasks it only needs those no other order beats on both energy and fit (`dominant_orders`). Listing
every order first is what ran out at 20 tasks: millions of routes within the horizon. Here routes grow
one task at a time, layer by layer, as labels (visited set, last task, start time there, energy spent,
need), and a label is dropped as soon as another with the same set and last task is no later, spends
no more and needs no more: every extension of it is then beaten by the same extension of the other.
Each layer is one batch of numpy operations, so a 20-task horizon holding millions of orders takes
seconds. Task sets are bit masks, so up to 56 tasks.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from capreq.allocate._decompose._columns import RouteColumn
from capreq.allocate._problem import TOL, AllocationProblem
from capreq.allocate._teams import Preprocessed

MAX_MASK_TASKS = 56  # task sets are int64 bit masks, with room for the last task in a sort key
MAX_LABELS = 3_000_000  # labels over all layers and types before giving up (memory, seconds)
CHUNK = 20_000  # labels extended at once


@dataclass
class _Layer:
    """Labels that visit the same number of tasks: parallel arrays, one entry per label."""

    mask: np.ndarray  # int64 bit set of visited tasks
    last: np.ndarray  # last task
    begin: np.ndarray  # start time at the last task
    energy: np.ndarray  # energy spent so far
    need: np.ndarray  # largest start + tail so far
    parent: np.ndarray  # index into the previous layer (-1 for the first)


def dominant_routes(
    problem: AllocationProblem,
    pre: Preprocessed,
    horizon: float,
    earliest: np.ndarray,
    tail: np.ndarray,
    allowed: list[set[tuple[int, int]]],
    limit: int = MAX_LABELS,
    deadline: float = math.inf,
) -> list[RouteColumn] | None:
    """The routes `dominant_orders(enumerate_routes(...))` keeps, by labelling; None past `limit` labels.

    None also when the clock passes `deadline` (a `time.perf_counter()` value) first.
    """
    found = dominant_routes_within(
        problem, pre, horizon, earliest, tail, allowed, limit, lowest=horizon, deadline=deadline
    )
    return None if found is None else found[0]


def dominant_routes_within(
    problem: AllocationProblem,
    pre: Preprocessed,
    horizon: float,
    earliest: np.ndarray,
    tail: np.ndarray,
    allowed: list[set[tuple[int, int]]],
    limit: int,
    lowest: float,
    deadline: float = math.inf,
) -> tuple[list[RouteColumn], float] | None:
    """The dominant routes of the longest horizon in [lowest, horizon] whose labels stay within `limit`.

    Past the limit the horizon drops to where 80 % of the limit's labels fit, and every label and
    route needing more is dropped; the labels dropped before were beaten by ones needing no more, so
    what is left is exactly the labelling at the lower horizon. None if even `lowest` holds too many
    (or the tasks are too many for bit masks).
    """
    if problem.n_tasks > MAX_MASK_TASKS:
        return None
    state = _Budget(horizon + TOL * (1 + horizon), limit, lowest, deadline)
    out: list[RouteColumn] = []
    for k in range(problem.n_types):
        columns = _routes_of_type(problem, pre, k, earliest, tail, allowed[k], state)
        if columns is None:
            return None
        out = [c for c in out if c.need <= state.horizon] + columns
    # the labelling ran on horizon + TOL (1 + horizon), as enumerate_routes does: undo that offset
    return out, min(horizon, (state.horizon - TOL) / (1 + TOL))


@dataclass
class _Budget:
    """The labelling's horizon (lowered when labels run past the limit) and the labels kept so far."""

    horizon: float
    limit: int
    lowest: float
    deadline: float  # time.perf_counter() past which the labelling gives up
    needs: list[np.ndarray] = dataclasses.field(default_factory=list)  # finished types' label needs

    def held(self, layers: list[_Layer]) -> int:
        """Labels within the horizon over the finished types and these layers."""
        return sum(int((n <= self.horizon).sum()) for n in self.needs) + sum(len(x.need) for x in layers)

    def lower(self, layers: list[_Layer]) -> bool:
        """Lower the horizon so that the labels fit (not below `lowest`); False if it is there already."""
        keep = int(0.8 * self.limit)
        if self.horizon <= self.lowest or keep <= 0:
            return False
        needs = np.concatenate([n[n <= self.horizon] for n in self.needs] + [x.need for x in layers])
        cut = float(np.partition(needs, keep)[keep])  # called only with more labels than the limit
        cut -= 1e-9 * (1.0 + cut)  # the labels needing less fit, with no label on the edge
        self.horizon = max(cut, self.lowest)
        _drop_beyond(layers, self.horizon)
        return True


def _drop_beyond(layers: list[_Layer], horizon: float) -> None:
    """Drop labels needing more than the horizon (their extensions need at least as much)."""
    remap = None
    for depth, layer in enumerate(layers):
        keep = layer.need <= horizon
        parent = layer.parent
        if remap is not None:
            parent = remap[parent]
            keep &= parent >= 0
        index = np.full(len(keep), -1)
        index[keep] = np.arange(int(keep.sum()))
        layers[depth] = _Layer(
            layer.mask[keep],
            layer.last[keep],
            layer.begin[keep],
            layer.energy[keep],
            layer.need[keep],
            parent[keep],
        )
        remap = index


def _routes_of_type(
    problem: AllocationProblem,
    pre: Preprocessed,
    k: int,
    earliest: np.ndarray,
    tail: np.ndarray,
    allowed: set[tuple[int, int]],
    state: _Budget,
) -> list[RouteColumn] | None:
    """Dominant routes of type k within the budget's horizon; None when they cannot fit its limit."""
    m = problem.n_tasks
    edge = np.zeros((m + 2, m + 2), dtype=bool)
    for i, j in allowed:
        edge[i, j] = True
    serves = np.ones(m + 2, dtype=bool)
    serves[:m] = pre.team_ub[k] > 0  # tasks no team of type k needs are never visited
    edge &= serves[:, None] & serves[None, :]
    budget = problem.energy_limit[k] * (1 + TOL) + TOL if problem.energy_model == "agent" else np.inf
    home = pre.energy_sp[k, :m, problem.terminal]  # least energy from a task back to u
    layers = [_first_layer(problem, k, edge, state.horizon, budget, earliest, tail, home)]
    while len(layers[-1].mask):
        if time.perf_counter() > state.deadline:
            return None
        layers.append(_extend(problem, k, layers[-1], edge, state.horizon, budget, earliest, tail, home))
        while state.held(layers) > state.limit:
            if time.perf_counter() > state.deadline or not state.lower(layers):
                return None
    if time.perf_counter() > state.deadline:  # closing the routes is one more pass over every label
        return None
    state.needs.append(np.concatenate([x.need for x in layers]))
    return _close(problem, k, layers, edge, state.horizon, budget)


def _first_layer(
    problem: AllocationProblem,
    k: int,
    edge: np.ndarray,
    horizon: float,
    budget: float,
    earliest: np.ndarray,
    tail: np.ndarray,
    home: np.ndarray,
) -> _Layer:
    """One label per task an agent of type k can go to first."""
    s, m = problem.start, problem.n_tasks
    first = np.arange(m)
    begin = np.maximum(problem.travel_time[k, s, :m], earliest)
    energy = problem.travel_energy[k, s, :m]
    keep = edge[s, :m] & (begin + tail <= horizon) & (energy + home <= budget)
    first = first[keep]
    return _Layer(
        np.left_shift(np.int64(1), first.astype(np.int64)),
        first,
        begin[keep],
        energy[keep],
        (begin + tail)[keep],
        np.full(len(first), -1),
    )


def _extend(
    problem: AllocationProblem,
    k: int,
    layer: _Layer,
    edge: np.ndarray,
    horizon: float,
    budget: float,
    earliest: np.ndarray,
    tail: np.ndarray,
    home: np.ndarray,
) -> _Layer:
    """Every label one task further, then the labels another of the same (set, last) dominates dropped."""
    pieces = [
        _moves(
            problem,
            k,
            layer,
            np.arange(start, min(start + CHUNK, len(layer.mask))),
            edge,
            horizon,
            budget,
            earliest,
            tail,
            home,
        )
        for start in range(0, len(layer.mask), CHUNK)
    ]
    parent, task, begin, energy = (np.concatenate([p[n] for p in pieces]) for n in range(4))
    need = np.maximum(layer.need[parent], begin + tail[task])
    mask = layer.mask[parent] | np.left_shift(np.int64(1), task.astype(np.int64))
    keep = _undominated(mask, task, begin, energy, need)
    return _Layer(mask[keep], task[keep], begin[keep], energy[keep], need[keep], parent[keep])


def _moves(
    problem: AllocationProblem,
    k: int,
    layer: _Layer,
    rows: np.ndarray,
    edge: np.ndarray,
    horizon: float,
    budget: float,
    earliest: np.ndarray,
    tail: np.ndarray,
    home: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """(parent, next task, start there, energy) of every feasible move from the labels `rows`.

    A chunk of labels at a time: the (labels x tasks) arrays of a whole 20-task layer took 0.6 GB.
    """
    m = problem.n_tasks
    travel, spend, stay = problem.travel_time[k], problem.travel_energy[k], problem.task_time[k]
    last = layer.last[rows]
    leave = layer.begin[rows] + stay[last]
    visited = (layer.mask[rows, None] >> np.arange(m)[None, :]) & 1
    begin = np.maximum(leave[:, None] + travel[last][:, :m], earliest[None, :])
    energy = layer.energy[rows, None] + spend[last][:, :m]
    ok = (
        (visited == 0)
        & edge[last][:, :m]
        & (begin + tail[None, :] <= horizon)
        & (energy + home[None, :] <= budget)
    )
    parent, task = np.nonzero(ok)
    return rows[parent], task, begin[parent, task], energy[parent, task]


def _undominated(
    mask: np.ndarray, last: np.ndarray, begin: np.ndarray, energy: np.ndarray, need: np.ndarray
) -> np.ndarray:
    """Indices of labels no other label with the same (mask, last) beats on begin, energy and need."""
    key = mask * MAX_MASK_TASKS + last  # one sort key per (set, last task); masks stay below 2**56
    order = np.lexsort((energy, begin, key))
    group = np.cumsum(_starts(key[order])) - 1
    firsts = np.flatnonzero(_starts(group))
    # a cheap first pass: each group's least-energy and least-need labels knock out most others
    keep = np.ones(len(order), dtype=bool)
    for value in (energy, need):
        least = np.minimum.reduceat(value[order], firsts)
        hits = np.flatnonzero(value[order] == least[group])
        _, first_hit = np.unique(group[hits], return_index=True)
        rival = order[hits[first_hit]][group]
        beaten = (
            (begin[rival] <= begin[order])
            & (energy[rival] <= energy[order])
            & (need[rival] <= need[order])
            & (rival != order)
        )
        keep &= ~(beaten & ~_same(rival, order, begin, energy, need))
    order, group = order[keep], group[keep]
    return np.sort(order[_pairwise(group, begin[order], energy[order], need[order])])


def _starts(group: np.ndarray) -> np.ndarray:
    """True where a sorted group index array starts a new group."""
    start = np.ones(len(group), dtype=bool)
    start[1:] = group[1:] != group[:-1]
    return start


def _same(a: np.ndarray, b: np.ndarray, *values: np.ndarray) -> np.ndarray:
    """Labels a and b agree on every value (a tie: only the pairwise pass may drop one of them)."""
    return np.logical_and.reduce([v[a] == v[b] for v in values])


def _pairwise(group: np.ndarray, begin: np.ndarray, energy: np.ndarray, need: np.ndarray) -> np.ndarray:
    """Mask of labels (sorted by group, then begin) that no earlier label of their group dominates."""
    dominated = np.zeros(len(group), dtype=bool)
    start = _starts(group)
    # only earlier labels can dominate a later one: compare each label with the one `offset` places
    # before it in its group, for every offset its group has
    place = np.arange(len(group)) - np.flatnonzero(start)[np.cumsum(start) - 1]
    active = np.flatnonzero(place >= 1)
    offset = 1
    while len(active):
        earlier = active - offset
        dominated[active] |= (energy[earlier] <= energy[active]) & (need[earlier] <= need[active])
        offset += 1
        active = active[place[active] >= offset]
    return ~dominated


def _close(
    problem: AllocationProblem, k: int, layers: list[_Layer], edge: np.ndarray, horizon: float, budget: float
) -> list[RouteColumn]:
    """Routes home to u from every label; per task set, orders beaten on energy and need dropped."""
    u = problem.terminal
    rows = []
    for depth, layer in enumerate(layers):
        if not len(layer.mask):
            continue
        finish = layer.begin + problem.task_time[k, layer.last] + problem.travel_time[k, layer.last, u]
        energy = layer.energy + problem.travel_energy[k, layer.last, u]
        ok = edge[layer.last, u] & (finish <= horizon) & (energy <= budget)
        index = np.flatnonzero(ok)
        rows.append(
            pd.DataFrame(
                {
                    "mask": layer.mask[index],
                    "energy": energy[index],
                    "finish": finish[index],
                    "need": np.maximum(layer.need[index], finish[index]),
                    "depth": depth,
                    "index": index,
                }
            )
        )
    if not rows:
        return []
    table = pd.concat(rows, ignore_index=True).sort_values(["mask", "energy", "need"], kind="stable")
    # Pareto on (energy, need) per task set: sorted by energy, keep a route only if it needs less
    # than every cheaper one (the same rule as _columns.dominant_orders)
    best_before = table.groupby("mask")["need"].cummin().groupby(table["mask"]).shift(fill_value=np.inf)
    kept = table[table["need"] < best_before - TOL]
    paths = _paths(layers, kept["depth"].to_numpy(), kept["index"].to_numpy())
    return [
        RouteColumn(k, path, float(energy), float(finish), float(need))
        for path, energy, finish, need in zip(
            paths, kept["energy"], kept["finish"], kept["need"], strict=True
        )
    ]


def _paths(layers: list[_Layer], depth: np.ndarray, index: np.ndarray) -> list[tuple[int, ...]]:
    """The tasks of each label (given by layer and index), first to last, by following parents."""
    out: list[tuple[int, ...]] = [()] * len(depth)
    for d in np.unique(depth):
        rows = np.flatnonzero(depth == d)
        at = index[rows]
        tasks = np.empty((len(rows), d + 1), dtype=np.int64)
        for level in range(d, -1, -1):
            tasks[:, level] = layers[level].last[at]
            at = layers[level].parent[at]
        for row, path in zip(rows, map(tuple, tasks.tolist()), strict=True):
            out[row] = path
    return out

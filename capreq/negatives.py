"""Learn capabilities and requirements from the invalid teams too (beyond the paper's LP).

An invalid team z of task i must fall short, by at least `margin`, on one capability c that task i
requires: a_c . z <= b_ci - margin. That is a disjunction over capabilities; once each negative is
assigned to one capability the problem splits into one LP per capability again (capreq.negatives_lp).
`fit_with_negatives` starts from the paper's solution (no negatives), then alternates:

1. every negative that the current model accepts (or excludes by less than margin/2) is assigned to the
   candidate capability that comes closest to cutting it, as a soft row of that capability's LP;
2. the changed LPs are re-solved (warm-started HiGHS);
3. a negative whose row still needs slack moves to the next untried candidate (or to a capability that
   already excludes it); after all candidates it is given up and stays accepted (noise robustness).

Only rows that matter are built: positives are reduced to the Pareto-minimal ones per (capability,
task) on the capability's support, negatives to the Pareto-maximal ones per task (a negative dominated
by another is excluded whenever the dominating one is), and capability c is a candidate for z only
when z's projection on supp(a_c) dominates no valid team of the task (otherwise a_c . z >= b_ci for
every a_c >= 0). Positives stay hard: after each solve b is clipped to the smallest positive total.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from capreq.errors import DataError, InfeasibleError, UnboundedError
from capreq.negatives_lp import CapabilityLP
from capreq.negatives_milp import solve_neighbourhood
from capreq.negatives_reduce import dominates_any, maximal_points, minimal_points

PLACEMENTS = ("tight", "midpoint")
POLISHES = ("milp", "none")


@dataclass
class NegativeFit:
    """Result of fit_with_negatives: the model, per-capability objective/status and diagnostics."""

    capabilities: np.ndarray  # (C, K), rows sum to 1, zero off the mask
    requirements: np.ndarray  # (C, M), zero off the mask
    objective: np.ndarray  # (C,) the paper's objective (eq. 6) at the returned solution
    status: list[str]  # per capability: the last LP solve's status
    negatives_accepted: int  # training negatives the returned model still accepts
    info: dict = field(default_factory=dict)


@dataclass
class _Data:
    """Validated training data and the reduced rows the LPs need."""

    teams: np.ndarray
    tasks: np.ndarray
    valid: np.ndarray
    capability_mask: np.ndarray
    requirement_mask: np.ndarray
    supports: list[np.ndarray]  # per capability: agent types on its mask
    cap_tasks: list[np.ndarray]  # per capability: tasks whose b_ci is free
    min_pos: dict[tuple[int, int], np.ndarray]  # (c, i) -> minimal positives projected on supports[c]
    neg_points: np.ndarray  # (R, K) Pareto-maximal negatives of each task
    neg_task: np.ndarray  # (R,)
    candidate: np.ndarray  # (R, C) bool: capability c can cut negative r


def _validate(teams, tasks, valid, capability_mask, requirement_mask):
    """Coerce and check shapes and values; raise DataError naming what is wrong."""
    cap_mask = np.asarray(capability_mask, dtype=bool)
    req_mask = np.asarray(requirement_mask, dtype=bool)
    if cap_mask.ndim != 2 or req_mask.ndim != 2 or cap_mask.shape[0] != req_mask.shape[0]:
        raise DataError(f"capability_mask {cap_mask.shape} and requirement_mask {req_mask.shape} must be "
                        "(C, K) and (C, M) with the same C")
    raw = np.asarray(teams)
    if raw.ndim != 2 or raw.shape[1] != cap_mask.shape[1]:
        raise DataError(f"teams must be (n, {cap_mask.shape[1]}), got {raw.shape}")
    team_arr = np.rint(raw).astype(np.int64) if raw.size else raw.astype(np.int64)
    if raw.size and not np.allclose(raw, team_arr):
        raise DataError("teams must hold integer agent counts")
    if (team_arr < 0).any():
        raise DataError(f"teams must be >= 0; row {int(np.argwhere(team_arr < 0)[0, 0])} is negative")
    task_arr = np.asarray(tasks, dtype=np.int64).ravel()
    valid_arr = np.asarray(valid, dtype=bool).ravel()
    if not len(task_arr) == len(valid_arr) == len(team_arr):
        raise DataError(f"{len(team_arr)} teams, {len(task_arr)} tasks, {len(valid_arr)} labels")
    if len(task_arr) and (task_arr.min() < 0 or task_arr.max() >= req_mask.shape[1]):
        raise DataError(f"task indices must lie in [0, {req_mask.shape[1]}), got "
                        f"[{task_arr.min()}, {task_arr.max()}]")
    for c in np.flatnonzero(~cap_mask.any(axis=1)):
        raise InfeasibleError(f"capability {c} is held by no agent type (its capability_mask row is "
                              "empty), so sum(a_c) = 1 is infeasible")
    return team_arr, task_arr, valid_arr, cap_mask, req_mask


def _by_task(tasks: np.ndarray, n_tasks: int) -> list[np.ndarray]:
    """Row indices of every task (one stable sort instead of n_tasks full scans)."""
    order = np.argsort(tasks, kind="stable")
    bounds = np.searchsorted(tasks[order], np.arange(n_tasks + 1))
    return [order[bounds[i]:bounds[i + 1]] for i in range(n_tasks)]


def _prepare(teams, tasks, valid, cap_mask, req_mask) -> _Data:
    """Reduce positives/negatives and find which capabilities can cut which negative."""
    n_caps, n_tasks = req_mask.shape
    supports = [np.flatnonzero(cap_mask[c]) for c in range(n_caps)]
    cap_tasks = [np.flatnonzero(req_mask[c]) for c in range(n_caps)]
    min_pos: dict[tuple[int, int], np.ndarray] = {}
    neg_points, neg_task, cand_blocks = [], [], []
    for i, rows in enumerate(_by_task(tasks, n_tasks)):
        pos = teams[rows[valid[rows]]]
        caps = np.flatnonzero(req_mask[:, i])
        if len(caps) and not len(pos):
            raise UnboundedError(f"task {i} requires capabilities {caps.tolist()} but has no valid team "
                                 f"in the data, so b[{caps[0]}, {i}] is unbounded")
        neg = maximal_points(teams[rows[~valid[rows]]])
        cand = np.zeros((len(neg), n_caps), dtype=bool)
        for c in caps:
            min_pos[(c, i)] = minimal_points(pos[:, supports[c]])
            cand[:, c] = ~dominates_any(neg[:, supports[c]], min_pos[(c, i)])
        neg_points.append(neg)
        neg_task.append(np.full(len(neg), i, dtype=np.int64))
        cand_blocks.append(cand)
    return _Data(teams, tasks, valid, cap_mask, req_mask, supports, cap_tasks, min_pos,
                 np.vstack(neg_points), np.concatenate(neg_task), np.vstack(cand_blocks))


def _extract(data: _Data, lps: list[CapabilityLP]) -> tuple[np.ndarray, np.ndarray]:
    """Current (A, b) from the LPs (b is the LP's u: the lowest positive total), cleaned."""
    n_caps, n_tasks = data.requirement_mask.shape
    cap = np.zeros((n_caps, data.capability_mask.shape[1]))
    req = np.zeros((n_caps, n_tasks))
    for c, lp in enumerate(lps):
        a_s, u_t, _ = lp.solution()
        cap[c, data.supports[c]] = a_s
        req[c, data.cap_tasks[c]] = u_t
    return _clean(data, cap, req)


def _clean(data: _Data, cap: np.ndarray, req: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove solver round-off: a >= 0 on the mask, rows sum to 1, b clipped to the lowest positive.

    The clip makes every training positive satisfy its constraints exactly (hard positives).
    """
    cap = np.where(data.capability_mask, np.clip(cap, 0.0, None), 0.0)
    sums = cap.sum(axis=1, keepdims=True)
    uniform = data.capability_mask / data.capability_mask.sum(axis=1, keepdims=True)
    cap = np.where(sums > 0, cap / np.where(sums > 0, sums, 1.0), uniform)
    out = np.zeros_like(req)
    for c in range(len(cap)):
        a_s = cap[c, data.supports[c]]
        for i in data.cap_tasks[c]:
            lowest = float((data.min_pos[(c, i)] @ a_s).min())
            out[c, i] = max(0.0, min(float(req[c, i]), lowest))
    return cap, out


def _unexcluded(data: _Data, cap: np.ndarray, req: np.ndarray, margin: float) -> int:
    """Reduced negatives that some capability could cut but none excludes by margin/2."""
    gaps = _margins(data, cap, req)
    cuttable = data.candidate.any(axis=1)
    return int((cuttable & (gaps.max(axis=1, initial=-np.inf) < margin / 2)).sum())


def _margins(data: _Data, cap: np.ndarray, req: np.ndarray) -> np.ndarray:
    """(R, C) b_ci - a_c . z for every reduced negative; -inf where c cannot cut it."""
    gap = req[:, data.neg_task].T - data.neg_points @ cap.T
    return np.where(data.candidate, gap, -np.inf)


def _paper_objective(cap: np.ndarray, req: np.ndarray, cap_mask: np.ndarray, alpha_b: float,
                     alpha_a: float) -> np.ndarray:
    """alpha_b/M * sum_i b_ci + alpha_a * min over the mask of a_ck, per capability."""
    smallest = np.array([cap[c, cap_mask[c]].min() for c in range(len(cap))])
    return alpha_b / max(req.shape[1], 1) * req.sum(axis=1) + alpha_a * smallest


def count_accepted(cap: np.ndarray, req: np.ndarray, teams: np.ndarray, tasks: np.ndarray,
                   tol: float = 1e-7) -> int:
    """How many of the given (negative) teams the model A y >= b - tol accepts."""
    accepted = 0
    for i, rows in enumerate(_by_task(np.asarray(tasks), req.shape[1])):
        caps = np.flatnonzero(req[:, i] != 0)  # rows with b_ci = 0 hold for every team (A, y >= 0)
        if not len(rows):
            continue
        if not len(caps):
            accepted += len(rows)
            continue
        totals = np.asarray(teams[rows], dtype=float) @ cap[caps].T
        accepted += int(np.all(totals >= req[caps, i] - tol, axis=1).sum())
    return accepted


class _Assignment:
    """Which capability LP holds each reduced negative, with the rows already built."""

    UNASSIGNED, GIVEN_UP = -1, -2

    def __init__(self, data: _Data, lps: list[CapabilityLP], margin: float) -> None:
        """Start with every negative unassigned."""
        n_neg, n_caps = data.candidate.shape
        self.data, self.lps, self.margin = data, lps, margin
        self.owner = np.full(n_neg, self.UNASSIGNED, dtype=np.int64)
        self.tried = np.zeros((n_neg, n_caps), dtype=bool)
        self.handles: dict[tuple[int, int], int] = {}
        self.changed: set[int] = set()

    def move(self, r: int, c: int) -> None:
        """Put negative r's soft row into capability c's LP (and switch it off where it was)."""
        old = int(self.owner[r])
        if old == c:
            return
        if old >= 0:
            self.lps[old].set_active(self.handles[(r, old)], False)
            self.changed.add(old)
        if c == self.GIVEN_UP:
            self.owner[r] = c
            return
        key = (r, c)
        if key in self.handles:
            self.lps[c].set_active(self.handles[key], True)
        else:
            i = int(self.data.neg_task[r])
            self.handles[key] = self.lps[c].add_negative(i, self.data.neg_points[r, self.data.supports[c]])
        self.owner[r] = c
        self.changed.add(c)

    def update(self, gaps: np.ndarray, max_attempts: int | None) -> int:
        """One reassignment sweep given the current gaps b - a.z; returns how many rows moved."""
        best_cap = np.argmax(gaps, axis=1)
        best = gaps[np.arange(len(gaps)), best_cap]
        owner = self.owner
        held = owner >= 0
        secured = np.zeros(len(owner), dtype=bool)
        secured[held] = gaps[np.flatnonzero(held), owner[held]] >= self.margin * (1 - 1e-6) - 1e-9
        need = (owner != self.GIVEN_UP) & ~secured & np.isfinite(best)
        moves = 0
        for r in np.flatnonzero(need):
            if best[r] >= self.margin / 2:  # already cut elsewhere: keep it there, free its old LP
                if owner[r] >= 0 and best_cap[r] != owner[r]:
                    self.move(r, int(best_cap[r]))
                    moves += 1
                continue
            options = self.data.candidate[r] & ~self.tried[r]
            if max_attempts is not None and self.tried[r].sum() >= max_attempts:
                options[:] = False
            if not options.any():
                self.move(r, self.GIVEN_UP)
                moves += 1
                continue
            choice = int(np.argmax(np.where(options, gaps[r], -np.inf)))
            self.tried[r, choice] = True
            self.move(r, choice)
            moves += 1
        return moves

    def active_rows(self) -> int:
        """Negatives currently held as rows of some capability LP."""
        return int((self.owner >= 0).sum())


def _unexcluded_tasks(data: _Data, cap: np.ndarray, req: np.ndarray, margin: float) -> set[int]:
    """Tasks holding a cuttable negative that no capability excludes by margin/2."""
    gaps = _margins(data, cap, req)
    open_rows = data.candidate.any(axis=1) & (gaps.max(axis=1, initial=-np.inf) < margin / 2)
    return {int(i) for i in np.unique(data.neg_task[open_rows])}


def _polish(data: _Data, cap: np.ndarray, req: np.ndarray, *, rounds: int, **milp_options
            ) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """Large-neighbourhood MILP search on the tasks that still accept negatives (see negatives_milp)."""
    margin = milp_options["margin"]
    free_tasks = _unexcluded_tasks(data, cap, req, margin)
    log: list[dict] = []
    for _ in range(rounds):
        before = _unexcluded(data, cap, req, margin)
        if not before:
            break
        new_cap, new_req, info = solve_neighbourhood(data, cap, req, free_tasks, **milp_options)
        after = before
        if info["solved"]:
            new_cap, new_req = _clean(data, new_cap, new_req)
            after = _unexcluded(data, new_cap, new_req, margin)
        log.append({**info, "unexcluded_before": before, "unexcluded_after": min(after, before)})
        if after < before:
            cap, req = new_cap, new_req
            free_tasks = _unexcluded_tasks(data, cap, req, margin)
            continue
        free_caps = data.requirement_mask[:, sorted(free_tasks)].any(axis=1)
        grown = {int(i) for i in np.flatnonzero(data.requirement_mask[free_caps].any(axis=0))}
        if grown <= free_tasks:
            break
        free_tasks |= grown
    return cap, req, log


def _place_midpoint(data: _Data, cap: np.ndarray, req: np.ndarray, tol: float) -> np.ndarray:
    """Lower each b_ci to the middle of the gap between its positives and the negatives only it cuts."""
    req = req.copy()
    for i in range(req.shape[1]):
        rows = np.flatnonzero(data.neg_task == i)
        totals = data.neg_points[rows] @ cap.T  # (r, C)
        for c in np.flatnonzero(data.requirement_mask[:, i]):
            cut = totals < req[:, i][None, :] - tol
            only_c = cut[:, c] & (cut.sum(axis=1) == 1)
            if not only_c.any():
                continue
            low = float(totals[only_c, c].max())
            req[c, i] = max(0.0, (low + req[c, i]) / 2)
    return req


def fit_with_negatives(teams: np.ndarray, tasks: np.ndarray, valid: np.ndarray,
                       capability_mask: np.ndarray, requirement_mask: np.ndarray, *,
                       alpha_b: float = 1.0, alpha_a: float = 0.25, margin: float = 1e-3,
                       slack_penalty: float = 10.0, max_rounds: int = 50,
                       max_attempts: int | None = None, gap_weight: float = 0.0,
                       placement: str = "midpoint", polish: str = "milp",
                       milp_node_limit: int = 500, milp_time_limit: float = 60.0,
                       milp_gap: float = 1e-2, milp_rounds: int = 4,
                       give_up_penalty: float | None = None, tol: float = 1e-7) -> NegativeFit:
    """Fit A, b accepting every valid team and excluding as many invalid ones as possible.

    margin: how far below b_ci an excluded team's a_c . z must fall (capability units; sum(a_c) = 1).
    slack_penalty: cost per unit by which a negative's row is violated (soft rows, so one mislabelled
        team cannot force the model); max_attempts: capabilities tried per negative before it is given
        up (None: all candidates); max_rounds: cap on assign/solve sweeps; placement: "tight" keeps b
        as high as the positives allow (the paper's choice), "midpoint" lowers b_ci to the middle of
        the gap to the negatives that only capability c excludes; tol: prediction tolerance used when
        counting accepted negatives.
    """
    if polish not in POLISHES:
        raise DataError(f"polish must be one of {POLISHES}, got {polish!r}")
    if placement not in PLACEMENTS:
        raise DataError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
    if margin <= tol or max_rounds < 0 or not 0 <= gap_weight < slack_penalty:
        raise DataError("need margin > tol, max_rounds >= 0 and 0 <= gap_weight < slack_penalty")
    started = time.perf_counter()
    teams, tasks, valid, cap_mask, req_mask = _validate(teams, tasks, valid, capability_mask,
                                                        requirement_mask)
    data = _prepare(teams, tasks, valid, cap_mask, req_mask)
    prepared = time.perf_counter()
    n_tasks = req_mask.shape[1]
    lps = [CapabilityLP(data.supports[c], data.cap_tasks[c], n_tasks,
                        [data.min_pos[(c, i)] for i in data.cap_tasks[c]], alpha_b=alpha_b,
                        alpha_a=alpha_a, slack_penalty=slack_penalty, margin=margin,
                        gap_weight=gap_weight)
           for c in range(len(data.supports))]
    solve_s, n_solves = 0.0, 0

    def solve(which) -> None:
        nonlocal solve_s, n_solves
        tick = time.perf_counter()
        for c in sorted(which):
            lps[c].solve()
        solve_s += time.perf_counter() - tick
        n_solves += len(which)

    solve(range(len(lps)))
    cap, req = _extract(data, lps)
    negative_teams, negative_tasks = teams[~valid], tasks[~valid]
    paper_accepted = count_accepted(cap, req, negative_teams, negative_tasks, tol)
    paper_obj = _paper_objective(cap, req, cap_mask, alpha_b, alpha_a)
    assignment = _Assignment(data, lps, margin)
    history, rounds = [], 0
    for rounds in range(1, max_rounds + 1):  # noqa: B007 - rounds is reported
        moved = assignment.update(_margins(data, cap, req), max_attempts)
        history.append({"moved": moved, "active": assignment.active_rows()})
        if not moved:
            break
        solve(assignment.changed)
        assignment.changed.clear()
        cap, req = _extract(data, lps)
    polish_info: list[dict] = []
    if polish == "milp":
        penalty = slack_penalty if give_up_penalty is None else give_up_penalty
        cap, req, polish_info = _polish(data, cap, req, alpha_b=alpha_b, alpha_a=alpha_a,
                                        margin=margin, give_up_penalty=penalty,
                                        node_limit=milp_node_limit, rel_gap=milp_gap,
                                        time_limit=milp_time_limit, rounds=milp_rounds)
    if placement == "midpoint":
        req = _place_midpoint(data, cap, req, tol)
    accepted = count_accepted(cap, req, negative_teams, negative_tasks, tol)
    info = {
        "method": "alternating-lp", "placement": placement, "margin": margin,
        "slack_penalty": slack_penalty, "gap_weight": gap_weight, "rounds": rounds, "lp_solves": n_solves,
        "solve_seconds": solve_s, "prepare_seconds": prepared - started,
        "seconds": time.perf_counter() - started, "negatives_total": int((~valid).sum()),
        "negatives_reduced": len(data.neg_points),
        "negatives_uncuttable": int((~data.candidate.any(axis=1)).sum()),
        "positive_rows": int(sum(len(v) for v in data.min_pos.values())),
        "active_negatives": assignment.active_rows(),
        "negative_rows_built": int(sum(lp.n_negative_rows for lp in lps)),
        "given_up": int((assignment.owner == _Assignment.GIVEN_UP).sum()),
        "paper_negatives_accepted": paper_accepted, "paper_objective": paper_obj.tolist(),
        "penalised_objective": [lp.penalised_objective() for lp in lps], "history": history,
        "milp": polish_info,
    }
    return NegativeFit(cap, req, _paper_objective(cap, req, cap_mask, alpha_b, alpha_a),
                       [lp.status for lp in lps], accepted, info)

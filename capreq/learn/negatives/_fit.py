"""Learn capabilities and requirements from the invalid teams too (beyond the paper's LP).

An invalid team z of task i must fall short, by at least `margin`, on one capability c that task i
requires: a_c . z <= b_ci - margin. That is a disjunction over capabilities; once each negative is
assigned to one capability the problem splits into one LP per capability again (capreq.learn.negatives._lp).
`fit_with_negatives` works on dominance-reduced rows (capreq.learn.negatives._data) in three steps:

1. alternate, starting from the paper's solution: every negative the model accepts (or excludes by less
   than margin/2) is put, as a soft row, into the LP of the candidate capability that comes closest to
   cutting it; the changed LPs are re-solved (warm-started HiGHS); a row that still needs slack moves to
   the next untried candidate (or to a capability that already cuts it), and after all candidates its
   negative is given up. Cheap, and it leaves only a handful of negatives accepted;
2. polish those exactly: a MILP over the disjunction, restricted to the tasks that still accept
   negatives (capreq.learn.negatives._milp), warm-started from step 1, grown if it cannot improve;
3. place each threshold mid-gap (placement="midpoint"): b_ci halfway between the lowest positive total
   and the highest total of the negatives that only capability c excludes, instead of at the positives
   (the paper's "tight" choice), so unseen teams in the gap are split instead of all rejected.

Positives are hard throughout: b is clipped to the smallest positive total after every solve. Noisy
labels cannot force the model: negative rows are soft (slack_penalty), a negative that no candidate can
cut is given up, and the MILP pays give_up_penalty per negative it leaves accepted.
"""

from __future__ import annotations

import time
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from capreq.errors import DataError
from capreq.learn.negatives._data import (
    NegativeData,
    clean,
    count_accepted,
    margins,
    prepare,
    unexcluded,
    unexcluded_tasks,
    validate,
)
from capreq.learn.negatives._lp import CapabilityLP
from capreq.learn.negatives._milp import cuttable_alone, solve_neighbourhood
from capreq.status import SolverStatus

PLACEMENTS = ("tight", "midpoint")  # fit_with_negatives(placement=...)
POLISHES = ("milp", "none")  # fit_with_negatives(polish=...)


@dataclass
class NegativeFit:
    """Result of `fit_with_negatives`: the model, per-capability objective and status, diagnostics.

    Attributes
    ----------
    capabilities : (C, K) float array
        The learned A; each row sums to 1, zero off the capability mask.
    requirements : (C, M) float array
        The learned b, zero off the requirement mask.
    objective : (C,) float array
        The paper's objective (eq. 6) of each capability at the returned solution.
    status : list of SolverStatus
        Per capability, the status of its last LP solve.
    negatives_accepted : int
        Training teams labelled invalid that the returned model still accepts.
    info : dict
        Diagnostics: method, rounds, LP solves, active and given-up negatives, reduced row
        counts, the paper solution's accepted negatives and objective, MILP neighbourhoods and
        timings.
    """

    capabilities: np.ndarray  # (C, K), rows sum to 1, zero off the mask
    requirements: np.ndarray  # (C, M), zero off the mask
    objective: np.ndarray  # (C,) the paper's objective (eq. 6) at the returned solution
    status: list[SolverStatus]  # per capability: the last LP solve's status
    negatives_accepted: int  # training negatives the returned model still accepts
    info: dict = field(default_factory=dict)


def _extract(data: NegativeData, lps: list[CapabilityLP]) -> tuple[np.ndarray, np.ndarray]:
    """Current (A, b) from the LPs (b is the LP's u: the lowest positive total), cleaned."""
    n_caps, n_tasks = data.requirement_mask.shape
    cap = np.zeros((n_caps, data.capability_mask.shape[1]))
    req = np.zeros((n_caps, n_tasks))
    for c, lp in enumerate(lps):
        a_s, u_t, _ = lp.solution()
        cap[c, data.supports[c]] = a_s
        req[c, data.cap_tasks[c]] = u_t
    return clean(data, cap, req)


def _paper_objective(
    cap: np.ndarray, req: np.ndarray, data: NegativeData, alpha_b: float, alpha_a: float
) -> np.ndarray:
    """alpha_b/M * sum_i b_ci + alpha_a * min over the floor of a_ck - column costs, per capability."""
    smallest = np.array(
        [
            cap[c, data.supports[c][data.floor_of(c)]].min(initial=np.inf) if len(data.supports[c]) else 0.0
            for c in range(len(cap))
        ]
    )
    smallest[~np.isfinite(smallest)] = 0.0
    costs = np.array([cap[c, data.supports[c]] @ data.cost_of(c) for c in range(len(cap))])
    return alpha_b / max(req.shape[1], 1) * req.sum(axis=1) + alpha_a * smallest - costs


class _Assignment:
    """Which capability LP holds each reduced negative, with the rows already built."""

    UNASSIGNED, GIVEN_UP = -1, -2

    def __init__(self, data: NegativeData, lps: list[CapabilityLP], margin: float) -> None:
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
        for r in np.flatnonzero(need).tolist():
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


def _drop_hopeless(data: NegativeData, cap: np.ndarray, req: np.ndarray, margin: float) -> int:
    """Stop counting negatives that no candidate could cut even alone (in the positives' hull)."""
    gaps = margins(data, cap, req)
    open_rows = np.flatnonzero(data.candidate.any(axis=1) & (gaps.max(axis=1) < margin / 2))
    dropped = 0
    for r in open_rows:
        for c in np.flatnonzero(data.candidate[r]):
            if not cuttable_alone(data, int(r), int(c), margin):
                data.candidate[r, c] = False
        dropped += int(not data.candidate[r].any())
    return dropped


def _polish(
    data: NegativeData,
    cap: np.ndarray,
    req: np.ndarray,
    *,
    rounds: int,
    max_binaries: int,
    **milp_options: Any,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Large-neighbourhood MILP search on the tasks that still accept negatives (see negatives_milp)."""
    margin = milp_options["margin"]
    budget_end = time.perf_counter() + milp_options.pop("time_limit")
    hopeless = _drop_hopeless(data, cap, req, margin)
    log: list[dict] = []
    free_tasks = unexcluded_tasks(data, cap, req, margin)
    for _ in range(rounds):
        before = unexcluded(data, cap, req, margin)
        remaining_s = budget_end - time.perf_counter()
        if not before or remaining_s <= 0:
            break
        new_cap, new_req, info = solve_neighbourhood(
            data, cap, req, free_tasks, max_binaries=max_binaries, time_limit=remaining_s, **milp_options
        )
        after = before
        if info["solved"]:
            new_cap, new_req = clean(data, new_cap, new_req)
            after = unexcluded(data, new_cap, new_req, margin)
        log.append({**info, "unexcluded_before": before, "unexcluded_after": min(after, before)})
        if after < before:
            cap, req = new_cap, new_req
            free_tasks = unexcluded_tasks(data, cap, req, margin)
            continue
        if info.get("skipped"):
            break
        free_caps = data.requirement_mask[:, sorted(free_tasks)].any(axis=1)
        grown = {int(i) for i in np.flatnonzero(data.requirement_mask[free_caps].any(axis=0))}
        if grown <= free_tasks:
            break
        free_tasks |= grown
    return cap, req, {"hopeless_negatives": hopeless, "neighbourhoods": log}


def _place_midpoint(data: NegativeData, cap: np.ndarray, req: np.ndarray, tol: float) -> np.ndarray:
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


def fit_with_negatives(
    teams: np.ndarray,
    tasks: np.ndarray,
    valid: np.ndarray,
    capability_mask: np.ndarray,
    requirement_mask: np.ndarray,
    *,
    alpha_b: float = 1.0,
    alpha_a: float = 0.25,
    margin: float = 1e-3,
    slack_penalty: float = 10.0,
    max_rounds: int = 50,
    max_attempts: int | None = None,
    gap_weight: float = 0.0,
    placement: str = "midpoint",
    polish: str = "milp",
    milp_node_limit: int = 500,
    milp_time_limit: float = 5.0,
    milp_gap: float = 1e-2,
    milp_rounds: int = 3,
    milp_max_binaries: int = 250,
    give_up_penalty: float | None = None,
    tol: float = 1e-7,
    floor: np.ndarray | None = None,
    column_cost: np.ndarray | None = None,
    dominance_key: np.ndarray | None = None,
) -> NegativeFit:
    """Fit A, b accepting every valid team and excluding as many invalid ones as possible.

    Every valid team stays accepted (hard rows); an invalid team z of task i is excluded when some
    capability c that task i requires falls short by `margin`: ``a_c . z <= b_ci - margin``. The
    steps (alternating LPs, MILP polish, threshold placement) are described in the module
    docstring of capreq.learn.negatives._fit.

    Parameters
    ----------
    teams : (n, K) int array-like
        Agents per type of each labelled team.
    tasks : (n,) int array-like
        Each team's task index.
    valid : (n,) bool array-like
        The labels.
    capability_mask : (C, K) bool array-like
        Which agent types may hold each capability (the paper's A1).
    requirement_mask : (C, M) bool array-like
        Which capabilities each task may require (the paper's B1).
    alpha_b : float, default 1.0
        Weight of the requirements in the paper's objective.
    alpha_a : float, default 0.25
        Weight of each capability's smallest entry in the paper's objective.
    margin : float, default 1e-3
        How far below b_ci an excluded team's ``a_c . z`` must fall, in capability units (each
        row a_c sums to 1 and counts are integers, so totals step by >= min a_ck).
    slack_penalty : float, default 10.0
        Cost per unit of violation of a negative's soft LP row (against a paper objective of
        order 1 per capability): high enough that cutting wins whenever it is possible, finite so
        an uncuttable (e.g. mislabelled) team costs slack instead of forcing A.
    max_rounds : int, default 50
        Cap on the assign/solve sweeps (2-6 are typical).
    max_attempts : int, optional
        Capabilities tried per negative before it is given up (None: all its candidates).
    gap_weight : float, default 0.0
        Weight of the gaps u_ci - l_ci in the LP objective (max-margin style); must be below
        `slack_penalty`.
    placement : {"midpoint", "tight"}, default "midpoint"
        "midpoint": each b_ci halfway between the lowest positive total and the highest total of
        the negatives only capability c excludes; "tight": b_ci at the lowest positive total (the
        paper's choice).
    polish : {"milp", "none"}, default "milp"
        Polish the negatives still accepted with a MILP over the disjunction, or not.
    milp_node_limit : int, default 500
        Branch-and-bound nodes per MILP neighbourhood.
    milp_time_limit : float, default 5.0
        Seconds, in total over all neighbourhoods (clean data needs < 1 s, so it only bites on
        heavily noisy labels, where the result then depends on machine speed).
    milp_gap : float, default 1e-2
        Relative MIP gap.
    milp_rounds : int, default 3
        MILP neighbourhoods tried.
    milp_max_binaries : int, default 250
        Larger neighbourhoods are skipped (clean synthetic cases need <= 200).
    give_up_penalty : float, optional
        The MILP's cost per negative left accepted (default: `slack_penalty`).
    tol : float, default 1e-7
        Prediction slack (``A y >= b - tol``) used when counting accepted negatives.
    floor : (K,) bool array-like, optional
        The columns alpha_a's min runs over (default: all); a level model floors only each agent
        type's cumulative column (capreq.learn._levels).
    column_cost : (K,) array-like, optional
        A cost per unit of each a_k in the objective (default none): a level model's difference
        penalty.
    dominance_key : (K,) bool array-like, optional
        Columns that determine every other column monotonically (a level model's y_k columns);
        the Pareto reductions then compare teams on them alone (same result, fewer dimensions).

    Returns
    -------
    NegativeFit
        The model, per-capability objective and status, the negatives still accepted and the
        diagnostics in ``info``.

    Raises
    ------
    DataError
        When an option is out of range (unknown polish or placement, ``margin <= tol``,
        ``max_rounds < 0``, gap_weight not in [0, slack_penalty)) or the data are malformed.
    InfeasibleError
        When a capability is held by no agent type (its row of capability_mask is empty).
    UnboundedError
        When a task requires capabilities but has no valid team.

    Examples
    --------
    One capability, two agent types, one task; the paper's LP (b = 1 at a = (0.5, 0.5)) would
    accept the invalid team (2, 0), learning from it moves a and b so that it is cut:

    >>> import numpy as np
    >>> teams = np.array([[3, 0], [0, 3], [1, 1], [2, 0]])
    >>> valid = np.array([True, True, True, False])
    >>> fit = fit_with_negatives(teams, np.zeros(4, int), valid, np.ones((1, 2), bool), np.ones((1, 1), bool))
    >>> fit.negatives_accepted, fit.info["paper_negatives_accepted"]
    (0, 1)
    >>> fit.status
    [<SolverStatus.OPTIMAL: 'optimal'>]
    """
    if polish not in POLISHES:
        raise DataError(f"polish must be one of {POLISHES}, got {polish!r}")
    if placement not in PLACEMENTS:
        raise DataError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
    if margin <= tol or max_rounds < 0 or not 0 <= gap_weight < slack_penalty:
        raise DataError("need margin > tol, max_rounds >= 0 and 0 <= gap_weight < slack_penalty")
    started = time.perf_counter()
    teams, tasks, valid, cap_mask, req_mask = validate(teams, tasks, valid, capability_mask, requirement_mask)
    data = prepare(teams, tasks, valid, cap_mask, req_mask, key=dominance_key)
    data.floor = None if floor is None else np.asarray(floor, dtype=bool)
    data.column_cost = None if column_cost is None else np.asarray(column_cost, dtype=float)
    prepared = time.perf_counter()
    n_tasks = req_mask.shape[1]
    lps = [
        CapabilityLP(
            data.supports[c],
            data.cap_tasks[c],
            n_tasks,
            [data.min_pos[(c, i)] for i in data.cap_tasks[c]],
            alpha_b=alpha_b,
            alpha_a=alpha_a,
            slack_penalty=slack_penalty,
            margin=margin,
            gap_weight=gap_weight,
            floor=data.floor_of(c),
            column_cost=data.cost_of(c),
        )
        for c in range(len(data.supports))
    ]
    solve_s, n_solves = 0.0, 0

    def solve(which: Collection[int]) -> None:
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
    paper_obj = _paper_objective(cap, req, data, alpha_b, alpha_a)
    assignment = _Assignment(data, lps, margin)
    history, rounds = [], 0
    for rounds in range(1, max_rounds + 1):  # noqa: B007 - rounds is reported
        moved = assignment.update(margins(data, cap, req), max_attempts)
        history.append({"moved": moved, "active": assignment.active_rows()})
        if not moved:
            break
        solve(assignment.changed)
        assignment.changed.clear()
        cap, req = _extract(data, lps)
    polish_info: dict = {"hopeless_negatives": 0, "neighbourhoods": []}
    if polish == "milp":
        penalty = slack_penalty if give_up_penalty is None else give_up_penalty
        cap, req, polish_info = _polish(
            data,
            cap,
            req,
            alpha_b=alpha_b,
            alpha_a=alpha_a,
            margin=margin,
            give_up_penalty=penalty,
            node_limit=milp_node_limit,
            rel_gap=milp_gap,
            time_limit=milp_time_limit,
            rounds=milp_rounds,
            max_binaries=milp_max_binaries,
        )
    if placement == "midpoint":
        req = _place_midpoint(data, cap, req, tol)
    accepted = count_accepted(cap, req, negative_teams, negative_tasks, tol)
    info = {
        "method": "alternating-lp" + ("+milp" if polish_info["neighbourhoods"] else ""),
        "placement": placement,
        "margin": margin,
        "slack_penalty": slack_penalty,
        "gap_weight": gap_weight,
        "rounds": rounds,
        "lp_solves": n_solves,
        "solve_seconds": solve_s,
        "prepare_seconds": prepared - started,
        "seconds": time.perf_counter() - started,
        "negatives_total": int((~valid).sum()),
        "negatives_reduced": len(data.neg_points),
        "negatives_uncuttable": int((~data.candidate.any(axis=1)).sum()),
        "positive_rows": int(sum(len(v) for v in data.min_pos.values())),
        "active_negatives": assignment.active_rows(),
        "negative_rows_built": int(sum(lp.n_negative_rows for lp in lps)),
        "given_up": int((assignment.owner == _Assignment.GIVEN_UP).sum()),
        "paper_negatives_accepted": paper_accepted,
        "paper_objective": paper_obj.tolist(),
        "penalised_objective": [lp.penalised_objective() for lp in lps],
        "history": history,
        "milp": polish_info,
    }
    return NegativeFit(
        cap,
        req,
        _paper_objective(cap, req, data, alpha_b, alpha_a),
        [lp.status for lp in lps],
        accepted,
        info,
    )

"""The per-capability LP learner of the paper (eq. 6-12): fit A and b to labelled teams.

One LP per capability c over its agent-type support S_c (A1) and its required tasks T_c (B1):

    max  alpha_b / |M| * sum_i b_ci + alpha_a * t
    s.t. y . a_c >= b_ci   for every positive team y of every task i in T_c
         t <= a_ck for k in S_c,  sum_k a_ck = 1,  a_c >= 0,  b_c >= 0,  zero off the patterns.

The default backend ("highs") keeps only the distinct Pareto-minimal positives of each (c, i) on S_c
(exact, see capreq.learn._reduce) and solves with scipy's HiGHS; "cvxpy" is the naive formulation
with every positive sample, kept as the reference and the benchmark baseline.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from capreq.errors import CapreqError, DataError, InfeasibleError, NotFittedError, UnboundedError
from capreq.learn._cvxpy import solve_capability_naive
from capreq.learn._levels import FitShape, LevelColumns, centre_levels, cumulative_levels
from capreq.learn._pattern_search import choose_fit, infer_patterns
from capreq.learn._pattern_select import check_n_capabilities, limit_rows
from capreq.learn._reduce import reduced_block, solve_blocks
from capreq.learn._samples import bool_matrix, check_samples, group_positives, predict_sparse
from capreq.learn.negatives import fit_with_negatives
from capreq.model import DEFAULT_TOL, FEATURES, CapabilityModel, level_capability
from capreq.status import SolverStatus

BACKENDS = ("highs", "cvxpy")  # CapabilityLearner(backend=...): reduced LP on HiGHS, naive cvxpy LP
DEFAULT_LEVEL_PENALTY = 0.01  # cost per unit of a difference between a type's level weights


class NoCapableTypeError(InfeasibleError, DataError):
    """A capability is held by no agent type: sum_k a_ck = 1 cannot hold (the LP is infeasible)."""


class NoPositiveTeamError(UnboundedError, DataError):
    """A task requires a capability but has no valid team in the data: b_ci is unbounded."""


_SOLVER_ERRORS: dict[SolverStatus, type[CapreqError]] = {
    SolverStatus.INFEASIBLE: InfeasibleError,
    SolverStatus.UNBOUNDED: UnboundedError,
}


class CapabilityLearner:
    """Learn agent capabilities A (C x K) and task requirements b (C x M) from labelled teams.

    A team y (agents per type) is predicted valid for task i when ``A @ y >= b[:, i]`` on every
    capability row. `fit` solves the paper's LP per capability (eq. 6-12) on the valid teams, or,
    with ``use_negatives=True``, also cuts as many invalid teams as it can.

    Parameters
    ----------
    capability_mask : (C, K) bool array
        Which agent types may hold each capability (the paper's A1); zero elsewhere.
    requirement_mask : (C, M) bool array
        Which capabilities each task may require (the paper's B1); zero elsewhere.
    alpha_b : float, default 1.0
        Weight of the requirements in the objective (must be > 0).
    alpha_a : float, default 0.25
        Weight of each capability's smallest entry, which keeps A away from zero (>= 0).
    backend : {"highs", "cvxpy"}, default "highs"
        "highs": scipy's HiGHS on the Pareto-minimal positives only (exact, much faster);
        "cvxpy": the naive formulation over every positive, the reference.
    use_negatives : bool, default False
        Also learn from the invalid teams (capreq.learn.negatives.fit_with_negatives).
    negative_options : dict, optional
        Keyword options of `fit_with_negatives` (margin, penalties, MILP budget).
    tol : float, default 1e-7
        Slack of the prediction ``A @ y >= b - tol``.
    on_degenerate : {"raise", "report"}, default "raise"
        "raise": an LP that cannot be solved (a capability no type holds, a required capability of a
        task without a valid team) is a named error before solving; "report": keep going, with the
        A and b rows 0 (infeasible) or b = +inf (unbounded) and the status in `status_`.
    cvxpy_solver : str, optional
        The cvxpy solver name (default: the first of HIGHS, CLARABEL, SCIPY, SCS installed).
    infer_pattern : bool, default False
        Treat the masks as a starting guess (all True = nothing known) and learn the sparsity
        patterns from the labelled teams, the invalid ones included (capreq.learn._pattern); A and
        b are then refitted on the inferred patterns, so `capabilities_` may have another number of
        rows than the masks. See docs/learning.md, "Unknown or wrong sparsity patterns".
    features : {"counts", "levels"}, default "counts"
        "counts": type k adds ``a_ck`` per agent (the paper's ``A @ y``); "levels": the j-th agent
        of type k adds a weight ``w_ckj``, non-negative and non-increasing in j (diminishing
        returns; equal weights are cumulative, ``w_ck1`` alone is "one is enough"), learned for j
        up to the largest count seen, with the last weight for every agent beyond
        (capreq.learn._levels). Needs the "highs" backend.
    level_penalty : float, default 0.01
        With "levels", the cost per unit of difference between consecutive level weights of a
        type: the model stays cumulative unless the labels say otherwise (>= 0).
    centre : bool, default True
        With "levels" and `use_negatives`, move the fitted level weights and thresholds to the
        middle of the room the labels leave (capreq.learn._levels.centre_levels; every training
        label kept); ``objective_`` stays the fit's, before centring.
    n_capabilities : int or "auto", optional
        With `infer_pattern`, the most capabilities to learn: the search's rows that cut fewest
        invalid teams go first; "auto" chooses the number by held-out error
        (capreq.learn._pattern_select, recorded in ``info_["pattern"]["selection"]``). None: as
        many as the search finds.
    selection_rng : numpy.random.Generator, optional
        Draws the held-out teams of ``n_capabilities="auto"`` (default ``default_rng(0)``).

    Attributes
    ----------
    capabilities_ : (C, K) float array
        The learned A (with "levels", what the first agent adds); each row sums to 1 on its mask.
    levels_ : (C, K, L) float array
        The level weights (with "counts", A as one level: every agent adds the same).
    requirements_ : (C, M) float array
        The learned b.
    objective_ : (C,) float array
        Each capability LP's objective (NaN when not solved, inf when unbounded).
    status_ : list of SolverStatus
        Each capability LP's status.
    negatives_accepted_ : int
        Training teams labelled invalid that the model accepts.
    fit_seconds_ : float
        Wall time of `fit`.
    info_ : dict
        Diagnostics: backend, sample counts, LP rows per capability, LP seconds, and ``forced_zero``
        ((capability, task) pairs whose b had to be 0 because a valid team holds none of it).

    Examples
    --------
    Two agent types, one capability both may hold, one task; the first team is valid:

    >>> import numpy as np
    >>> learner = CapabilityLearner(np.array([[True, True]]), np.array([[True]]))
    >>> teams = np.array([[2, 0], [0, 1], [1, 0]])
    >>> learner = learner.fit(teams, tasks=np.array([0, 0, 0]), valid=np.array([True, True, False]))
    >>> learner.predict(teams, tasks=np.array([0, 0, 0])).tolist()
    [True, True, False]
    >>> learner.status_
    [<SolverStatus.OPTIMAL: 'optimal'>]
    """

    capabilities_: np.ndarray  # set by fit (annotated here for the type checker)
    requirements_: np.ndarray
    levels_: np.ndarray

    def __init__(
        self,
        capability_mask: np.ndarray,
        requirement_mask: np.ndarray,
        *,
        alpha_b: float = 1.0,
        alpha_a: float = 0.25,
        backend: str = "highs",
        use_negatives: bool = False,
        negative_options: dict | None = None,
        tol: float = DEFAULT_TOL,
        on_degenerate: str = "raise",
        cvxpy_solver: str | None = None,
        infer_pattern: bool = False,
        features: str = "counts",
        level_penalty: float = DEFAULT_LEVEL_PENALTY,
        centre: bool = True,
        n_capabilities: int | str | None = None,
        selection_rng: np.random.Generator | None = None,
    ) -> None:
        """Store the sparsity patterns and options (checked by `fit`)."""
        self.capability_mask = capability_mask
        self.requirement_mask = requirement_mask
        self.alpha_b = alpha_b
        self.alpha_a = alpha_a
        self.backend = backend
        self.use_negatives = use_negatives
        self.negative_options = negative_options
        self.tol = tol
        self.on_degenerate = on_degenerate
        self.cvxpy_solver = cvxpy_solver
        self.infer_pattern = infer_pattern
        self.features = features
        self.level_penalty = level_penalty
        self.centre = centre
        self.n_capabilities = n_capabilities
        self.selection_rng = selection_rng

    # ------------------------------------------------------------------ fitting
    def fit(self, teams: np.ndarray, tasks: np.ndarray, valid: np.ndarray) -> CapabilityLearner:
        """Solve one LP per capability on the labelled teams; returns self."""
        start = time.perf_counter()
        cap_mask, req_mask = self._checked_masks()
        self._check_options()
        teams, tasks, valid = check_samples(teams, tasks, valid, cap_mask.shape[1], req_mask.shape[1])
        self.info_: dict[str, Any] = {
            "backend": self.backend,
            "features": self.features,
            "n_samples": len(teams),
            "n_positives": int(valid.sum()),
        }
        columns = None
        if self.features == "levels" and not self.infer_pattern:  # the refit expands on its own masks
            columns = LevelColumns.from_teams(teams)
            self.info_["n_levels"] = columns.n_levels.tolist()
        shape = FitShape(columns, self.level_penalty)
        fit_teams, fit_mask = shape.teams(teams), shape.mask(cap_mask)
        if self.infer_pattern:
            self._fit_inferred(teams, tasks, valid, cap_mask, req_mask)
        elif self.use_negatives:
            self._fit_with_negatives(fit_teams, tasks, valid, fit_mask, req_mask, shape)
        else:
            self._fit_paper(fit_teams, tasks, valid, fit_mask, req_mask, shape)
        if not self.infer_pattern:
            self.levels_ = shape.weights(self.capabilities_)
            if columns is not None and self.use_negatives and self.centre:
                # The fit maximises thresholds, so a level step lands at the lowest count a valid
                # team shows; centring moves it between the labels (every training label kept).
                self.levels_, self.requirements_ = centre_levels(
                    self.levels_,
                    self.requirements_,
                    teams,
                    tasks,
                    valid,
                    level_penalty=self.level_penalty,
                    tol=self.tol,
                )
            self.capabilities_ = self.levels_[:, :, 0].copy()
        negatives = ~valid
        self.negatives_accepted_ = int(np.sum(self._predict(teams[negatives], tasks[negatives])))
        self.fit_seconds_ = time.perf_counter() - start
        return self

    def _fit_paper(
        self,
        teams: np.ndarray,
        tasks: np.ndarray,
        valid: np.ndarray,
        cap_mask: np.ndarray,
        req_mask: np.ndarray,
        shape: FitShape,
    ) -> None:
        """The paper's LP, one per capability (degenerate inputs checked before solving)."""
        n_caps, n_types = cap_mask.shape
        n_tasks = req_mask.shape[1]
        positives = group_positives(teams, tasks, valid, n_tasks)
        no_positive = np.array([len(p) == 0 for p in positives])
        self.capabilities_ = np.zeros((n_caps, n_types))
        self.requirements_ = np.zeros((n_caps, n_tasks))
        self.objective_ = np.full(n_caps, np.nan)
        self.status_ = [SolverStatus.OPTIMAL] * n_caps
        self.info_.update(rows=[0] * n_caps, forced_zero=[])
        solvable, required_of = [], {}
        for cap in range(n_caps):
            required = req_mask[cap].copy()
            if self._degenerate_status(cap, cap_mask[cap], required, positives) == SolverStatus.INFEASIBLE:
                self.status_[cap] = SolverStatus.INFEASIBLE
                continue
            required &= ~no_positive  # only reachable in "report" mode: those b become +inf below
            required_of[cap] = required
            solvable.append(cap)
        lp_start = time.perf_counter()
        solutions = self._solve(solvable, cap_mask, required_of, positives, teams[valid], tasks[valid], shape)
        self.info_["lp_seconds"] = time.perf_counter() - lp_start
        for cap, (a, status, n_rows) in zip(solvable, solutions, strict=True):
            self.info_["rows"][cap] = n_rows
            self._finish(
                cap, a, status, cap_mask[cap], required_of[cap], req_mask[cap] & no_positive, positives
            )

    def _solve(
        self,
        caps: list[int],
        cap_mask: np.ndarray,
        required_of: dict[int, np.ndarray],
        positives: list[np.ndarray],
        pos_teams: np.ndarray,
        pos_tasks: np.ndarray,
        shape: FitShape,
    ) -> list[tuple[np.ndarray, SolverStatus, int]]:
        """Solve the LPs of `caps` with the chosen backend; (a, status, sample rows) per capability."""
        n_types, n_tasks = cap_mask.shape[1], len(positives)
        if self.backend == "highs":
            blocks = [
                reduced_block(
                    cap_mask[c],
                    required_of[c],
                    positives,
                    n_tasks,
                    self.alpha_b,
                    self.alpha_a,
                    shape.floor,
                    shape.column_cost,
                    key=shape.floor,
                )
                for c in caps
            ]
            return [
                (a, status, blk.n_rows)
                for (a, status), blk in zip(solve_blocks(blocks, n_types), blocks, strict=True)
            ]

        out = []
        for cap in caps:
            a, _, _, status = solve_capability_naive(
                pos_teams,
                pos_tasks,
                cap_mask[cap],
                required_of[cap],
                self.alpha_b,
                self.alpha_a,
                self.cvxpy_solver,
            )
            out.append((a, status, len(pos_tasks)))
        return out

    def _finish(
        self,
        cap: int,
        a: np.ndarray,
        status: SolverStatus,
        support: np.ndarray,
        required: np.ndarray,
        unbounded: np.ndarray,
        positives: list[np.ndarray],
    ) -> None:
        """Store one capability's cleaned solution, objective and status."""
        if status != SolverStatus.OPTIMAL:
            self._raise_or_report(
                _SOLVER_ERRORS.get(status, CapreqError), f"capability {cap}: the LP solver reports {status}"
            )
            self.status_[cap] = status
            return
        a, b = self._tighten(cap, a, support, required, positives)
        self.capabilities_[cap], self.requirements_[cap] = a, b
        self.objective_[cap] = self._objective(a, b, support)
        if unbounded.any():
            self.requirements_[cap, unbounded] = np.inf
            self.objective_[cap], self.status_[cap] = np.inf, SolverStatus.UNBOUNDED

    def _fit_inferred(
        self,
        teams: np.ndarray,
        tasks: np.ndarray,
        valid: np.ndarray,
        cap_mask: np.ndarray,
        req_mask: np.ndarray,
    ) -> None:
        """Search the patterns (capreq.learn._pattern_search), then refit this learner's method on them."""
        labelled = np.bincount(tasks, minlength=req_mask.shape[1]) > 0
        empty = np.flatnonzero(labelled & (np.bincount(tasks[valid], minlength=req_mask.shape[1]) == 0))
        if len(empty):
            self._raise_or_report(
                NoPositiveTeamError,
                f"task(s) {empty[:10].tolist()} have labelled teams but no valid one, so their "
                "requirements are unbounded; add valid teams for these tasks",
            )
        search = infer_patterns(
            teams, tasks, valid, cap_mask, req_mask, raise_errors=self.on_degenerate == "raise"
        )
        selection = None
        if self.n_capabilities is not None:
            rng = self.selection_rng if self.selection_rng is not None else np.random.default_rng(0)
            guesses = (cap_mask, req_mask)
            search, selection = limit_rows(
                search, teams, tasks, valid, guesses, self.n_capabilities, rng, self.tol
            )
        options = {
            **self._options(),
            "infer_pattern": False,
            "on_degenerate": "report",
            "n_capabilities": None,
        }
        refit = CapabilityLearner(search.capability_mask, search.requirement_mask, **options)
        refit.fit(teams, tasks, valid)
        chosen = choose_fit(search, refit, teams, tasks, valid, self.tol)
        self.capabilities_, self.requirements_ = chosen.capabilities, chosen.requirements
        # the search's own rows are a cumulative model; the refit carries its level weights
        self.levels_ = (
            refit.levels_ if chosen.info["model"] == "refit" else cumulative_levels(chosen.capabilities)
        )
        self.objective_, self.status_ = chosen.objective, chosen.status
        self.info_.update(refit.info_)
        self.info_["pattern"] = {**chosen.info, "selection": selection}

    def _options(self) -> dict[str, Any]:
        """The constructor's options (all but the masks; learned attributes end in _)."""
        skip = ("capability_mask", "requirement_mask")
        return {k: v for k, v in vars(self).items() if k not in skip and not k.endswith("_")}

    def _fit_with_negatives(
        self,
        teams: np.ndarray,
        tasks: np.ndarray,
        valid: np.ndarray,
        cap_mask: np.ndarray,
        req_mask: np.ndarray,
        shape: FitShape,
    ) -> None:
        """Delegate to capreq.learn.negatives and copy its result onto the learner."""
        for cap in range(cap_mask.shape[0]):
            if not cap_mask[cap].any():
                self._raise_or_report(NoCapableTypeError, _no_type_message(cap))
        positives = group_positives(teams, tasks, valid, req_mask.shape[1])
        no_positive = np.array([len(p) == 0 for p in positives], dtype=bool)
        # "report": as the plain learner, fit without the tasks no valid team reaches; their b is +inf
        unbounded = req_mask & no_positive[None, :] & (self.on_degenerate == "report")
        req_mask = req_mask & ~unbounded
        options = {"tol": self.tol, **(self.negative_options or {})}
        result = fit_with_negatives(
            teams,
            tasks,
            valid,
            cap_mask,
            req_mask,
            alpha_b=self.alpha_b,
            alpha_a=self.alpha_a,
            **shape.negative_options(),
            **options,
        )
        self.capabilities_ = np.asarray(result.capabilities, dtype=float)
        self.requirements_ = np.asarray(result.requirements, dtype=float)
        self.objective_ = np.asarray(result.objective, dtype=float)
        self.status_ = list(result.status)
        for cap in np.flatnonzero(unbounded.any(axis=1)).tolist():
            self.requirements_[cap, unbounded[cap]] = np.inf
            self.objective_[cap], self.status_[cap] = np.inf, SolverStatus.UNBOUNDED
        self.info_["negatives"] = dict(result.info)
        self.info_["negatives_accepted_reported"] = int(result.negatives_accepted)

    def _degenerate_status(
        self, cap: int, support: np.ndarray, required: np.ndarray, positives: list[np.ndarray]
    ) -> SolverStatus:
        """Named error (or the status to report) for the two inputs that break the LP."""
        if not support.any():
            self._raise_or_report(NoCapableTypeError, _no_type_message(cap))
            return SolverStatus.INFEASIBLE
        empty = [int(i) for i in np.flatnonzero(required) if len(positives[i]) == 0]
        if empty and self.alpha_b > 0:
            self._raise_or_report(
                NoPositiveTeamError,
                f"capability {cap}: task(s) {empty[:10]} require it (requirement_mask is True) but "
                "have no valid team in the data, so b is unbounded; add valid teams for these tasks "
                "or set their requirement_mask entries to False",
            )
            return SolverStatus.UNBOUNDED
        return SolverStatus.OPTIMAL

    def _raise_or_report(self, error: type[CapreqError], message: str) -> None:
        """Raise `error(message)` unless on_degenerate == "report" (then the status is kept)."""
        if self.on_degenerate != "report":
            raise error(message)

    def _tighten(
        self, cap: int, a: np.ndarray, support: np.ndarray, required: np.ndarray, positives: list[np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Clean the solver's a (clip, zero off support, renormalise); b_ci = min over positives y.a.

        b_ci = min y.a is the LP's optimal b for the given a, so this only removes solver round-off and
        guarantees that every training positive satisfies the learned constraint exactly.
        """
        a = np.where(support, np.clip(a, 0.0, None), 0.0)
        a = a / a.sum()
        b = np.zeros(len(required))
        for task in np.flatnonzero(required):
            if len(positives[task]):
                b[task] = max(0.0, float(np.min(positives[task] @ a)))
                if b[task] == 0.0:
                    self.info_["forced_zero"].append((cap, int(task)))
        return a, b

    def _objective(self, a: np.ndarray, b: np.ndarray, support: np.ndarray) -> float:
        """The LP objective of (a, b)."""
        return float(self.alpha_b / len(b) * b.sum() + self.alpha_a * a[support].min())

    def _checked_masks(self) -> tuple[np.ndarray, np.ndarray]:
        """The two sparsity patterns as bool arrays with matching capability counts."""
        cap_mask = bool_matrix(self.capability_mask, "capability_mask")
        req_mask = bool_matrix(self.requirement_mask, "requirement_mask")
        if cap_mask.shape[0] != req_mask.shape[0]:
            raise DataError(
                f"capability_mask has {cap_mask.shape[0]} capabilities (rows), "
                f"requirement_mask {req_mask.shape[0]}"
            )
        if req_mask.shape[1] == 0:
            raise DataError("requirement_mask has no task columns")
        return cap_mask, req_mask

    def _check_options(self) -> None:
        """Reject option values the LP cannot use."""
        if self.backend not in BACKENDS:
            raise DataError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.on_degenerate not in ("raise", "report"):
            raise DataError(f"on_degenerate must be 'raise' or 'report', got {self.on_degenerate!r}")
        if not (np.isfinite(self.alpha_b) and self.alpha_b > 0):
            raise DataError(f"alpha_b must be a positive number, got {self.alpha_b!r}")
        if not (np.isfinite(self.alpha_a) and self.alpha_a >= 0):
            raise DataError(f"alpha_a must be a non-negative number, got {self.alpha_a!r}")
        if self.features not in FEATURES:
            raise DataError(f"features must be one of {FEATURES}, got {self.features!r}")
        if self.features == "levels" and self.backend != "highs":
            raise DataError("features='levels' needs backend='highs' (the cvxpy reference fits counts only)")
        if not (np.isfinite(self.level_penalty) and self.level_penalty >= 0):
            raise DataError(f"level_penalty must be a non-negative number, got {self.level_penalty!r}")
        check_n_capabilities(self.n_capabilities)
        if self.n_capabilities is not None and not self.infer_pattern:
            raise DataError("n_capabilities needs infer_pattern=True (else the masks give the capabilities)")

    # ------------------------------------------------------------------ using the fit
    def _check_fitted(self) -> None:
        """Raise NotFittedError before fit."""
        if not hasattr(self, "capabilities_"):
            raise NotFittedError("CapabilityLearner is not fitted yet: call fit(teams, tasks, valid)")

    def predict(self, teams: np.ndarray, tasks: np.ndarray) -> np.ndarray:
        """(n,) bool: A y >= b_task - tol on every capability row."""
        self._check_fitted()
        n_types = self.capabilities_.shape[1]
        teams, tasks, _ = check_samples(teams, tasks, None, n_types, self.requirements_.shape[1])
        return self._predict(teams, tasks)

    def _predict(self, teams: np.ndarray, tasks: np.ndarray) -> np.ndarray:
        """predict on checked samples: the level weights' totals against b."""
        if self.levels_.shape[2] == 1:  # every agent adds the same: the sparse A @ y path
            return predict_sparse(self.capabilities_, self.requirements_, teams, tasks, self.tol)
        totals = level_capability(self.levels_, teams)
        return np.all(totals >= self.requirements_[:, tasks].T - self.tol, axis=1)

    def to_model(self, agent_types: list[str], capabilities: list[str], tasks: list[str]) -> CapabilityModel:
        """The fitted A and b as a named CapabilityModel (fit settings and statuses in meta)."""
        self._check_fitted()
        meta = {
            "alpha_b": self.alpha_b,
            "alpha_a": self.alpha_a,
            "backend": self.backend,
            "use_negatives": self.use_negatives,
            "infer_pattern": self.infer_pattern,
            "features": self.features,
            "status": list(self.status_),
            "objective": [float(v) if np.isfinite(v) else None for v in self.objective_],
            "negatives_accepted": self.negatives_accepted_,
        }
        return CapabilityModel(
            tuple(agent_types),
            tuple(capabilities),
            tuple(tasks),
            self.capabilities_.copy(),
            self.requirements_.copy(),
            self.tol,
            meta,
            self.levels_.copy() if self.features == "levels" else None,
        )


def _no_type_message(cap: int) -> str:
    """Message of NoCapableTypeError."""
    return (
        f"capability {cap} is held by no agent type (its capability_mask row is all False), so "
        "sum_k a_ck = 1 is infeasible; give it at least one agent type or drop the capability"
    )

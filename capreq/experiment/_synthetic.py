"""Seeded ground truth for the paper's computational evaluation (Sec. V, Table of cases 0-7).

A ground truth is (A^g, b^g) plus one configuration space per task; a team is valid iff
A^g y >= b^g_i (the paper's eq. 13). The generation rule, for a case with M tasks, K = 6 agent types,
C capabilities and n_s = 5 agents per type:

1. Relevant agent types: each task involves a fixed number of types (CaseSpec.relevant_types, e.g.
   case 0: 4 types for all 8 tasks; cases 1-3: 4 types for 2 tasks and 5 for 6; cases 4-7: 5 types for
   all but 1 or 2 tasks), chosen uniformly; its space is {0..5}^K on those types minus the empty team
   (4 types: 1295 teams, 5 types: 7775), which reproduces the paper's mean space sizes 1.5k/6k/7.5k
   as closely as whole type counts allow (1.3k / 6.2k / 7.5k).
2. Sparsity of A^g: each capability is held by 2 or 3 agent types (uniform), every agent type holds at
   least one capability; values U(0.2, 1.0) on the pattern, each row normalised to sum 1.
3. Sparsity of b^g: each task requires 2 or 3 capabilities (uniform), drawn among the capabilities
   that at least one of its relevant types holds.
4. Thresholds: each task draws a target valid share s ~ U(0.25, 0.6); its r requirements are set in
   turn, each to the value of A^g_c y that keeps a share s^(1/r) of the teams still valid (a quantile
   over the space, never below the smallest positive value), so ties aside a share s stays valid.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from capreq.errors import DataError
from capreq.learn import predict_sparse
from capreq.model import level_capability
from capreq.space import TeamSpace

N_PER_TYPE = 5
HOLDERS_PER_CAPABILITY = (2, 3)
REQUIREMENTS_PER_TASK = (2, 3)
CAPABILITY_RANGE = (0.2, 1.0)
VALID_SHARE_RANGE = (0.25, 0.6)


@dataclass(frozen=True)
class CaseSpec:
    """One row of the paper's Table of test cases, plus the relevant-type rule that sizes its spaces.

    Attributes
    ----------
    case : int
        The case number (0-7).
    n_tasks, n_types, n_capabilities : int
        M, K and C.
    n_s : int
        The most agents of each type in a team.
    relevant_types : tuple of (int, int)
        (types per task, number of such tasks) pairs.
    paper_mean_space : float
        The paper's mean configuration-space size.
    paper_entire_s, paper_random_s : float
        The paper's fit times (s) on the entire space and on random samples.

    Examples
    --------
    >>> spec = CASES[1]
    >>> spec.type_counts(), spec.mean_space()
    ([4, 4, 5, 5, 5, 5, 5, 5], 6155.0)
    """

    case: int
    n_tasks: int
    n_types: int
    n_capabilities: int
    n_s: int
    relevant_types: tuple[tuple[int, int], ...]  # (types per task, number of such tasks)
    paper_mean_space: float
    paper_entire_s: float
    paper_random_s: float

    def type_counts(self) -> list[int]:
        """Relevant types per task, in task order before shuffling."""
        return [size for size, count in self.relevant_types for _ in range(count)]

    def mean_space(self) -> float:
        """Mean configuration-space size per task this spec produces."""
        return float(np.mean([(self.n_s + 1) ** n - 1 for n in self.type_counts()]))


def _spec(
    case: int,
    n_tasks: int,
    n_caps: int,
    relevant: tuple[tuple[int, int], ...],
    paper_mean: float,
    entire_s: float,
    random_s: float,
) -> CaseSpec:
    """A CaseSpec with K = 6 and n_s = 5 (as in every row of the paper's Table)."""
    return CaseSpec(case, n_tasks, 6, n_caps, N_PER_TYPE, relevant, paper_mean, entire_s, random_s)


# The paper's Table of test cases 0-7 (fit times in s on the paper's Apple M1); the keys are
# capreq.config.EVALUATION_CASES.
CASES: dict[int, CaseSpec] = {
    0: _spec(0, 8, 8, ((4, 8),), 1500, 5.8, 0.6),
    1: _spec(1, 8, 8, ((4, 2), (5, 6)), 6000, 20.7, 0.5),
    2: _spec(2, 8, 16, ((4, 2), (5, 6)), 6000, 51.2, 1.1),
    3: _spec(3, 8, 32, ((4, 2), (5, 6)), 6000, 104.7, 2.6),
    4: _spec(4, 20, 8, ((4, 1), (5, 19)), 7500, 59.8, 1.4),
    5: _spec(5, 40, 8, ((4, 2), (5, 38)), 7500, 108.4, 2.7),
    6: _spec(6, 40, 16, ((4, 2), (5, 38)), 7500, 275.1, 5.9),
    7: _spec(7, 40, 32, ((4, 2), (5, 38)), 7500, 542.1, 12.0),
}


@dataclass
class GroundTruth:
    """A^g, b^g, their sparsity patterns and every task's configuration space.

    Attributes
    ----------
    spec : CaseSpec
        The case it was drawn for.
    A : (C, K) float array
        The true capabilities; each row sums to 1.
    b : (C, M) float array
        The true requirements.
    spaces : list of TeamSpace
        Each task's configuration space.
    levels : (C, K, L) float array or None
        The level weights of a non-cumulative truth (`capreq.experiment.make_shaped_truth`): the
        j-th agent of type k adds ``levels[c, k, j - 1]``; None: every agent adds ``A[c, k]``.
    capability_mask, requirement_mask : bool array
        The true patterns ``A > 0`` and ``b > 0`` (the paper's A1 and B1).

    Examples
    --------
    >>> import numpy as np
    >>> truth = make_ground_truth(0, np.random.default_rng(0))
    >>> teams, tasks, valid = truth.dataset()
    >>> teams.shape, truth.space_sizes()[:3].tolist(), bool(np.all(truth.labels(teams, tasks) == valid))
    ((10360, 6), [1295, 1295, 1295], True)
    """

    spec: CaseSpec
    A: np.ndarray  # (C, K)
    b: np.ndarray  # (C, M)
    spaces: list[TeamSpace]
    levels: np.ndarray | None = None  # (C, K, L) level weights of a non-cumulative truth

    @property
    def capability_mask(self) -> np.ndarray:
        """The true pattern of A (the paper's A1)."""
        return self.A > 0

    @property
    def requirement_mask(self) -> np.ndarray:
        """The true pattern of b (the paper's B1)."""
        return self.b > 0

    def labels(self, teams: np.ndarray, tasks: np.ndarray) -> np.ndarray:
        """True labels: A^g y >= b^g_task (paper eq. 13), or the level weights' totals >= b^g_task."""
        if self.levels is None:
            return predict_sparse(self.A, self.b, teams, tasks)
        totals = level_capability(self.levels, teams)
        return np.all(totals >= self.b[:, np.asarray(tasks)].T - 1e-9, axis=1)

    @cached_property
    def _entire(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The entire configuration space of every task with true labels (computed once)."""
        blocks = [space.enumerate() for space in self.spaces]
        teams = np.concatenate(blocks)
        tasks = np.repeat(np.arange(len(blocks)), [len(blk) for blk in blocks])
        return teams, tasks, self.labels(teams, tasks)

    def dataset(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(teams, tasks, valid) over the entire configuration space of every task."""
        teams, tasks, valid = self._entire
        return teams.copy(), tasks.copy(), valid.copy()

    def random_subset(
        self, per_task: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(teams, tasks, valid) with at most `per_task` distinct random teams of each task."""
        blocks = [space.sample(per_task, rng) for space in self.spaces]
        teams = np.concatenate(blocks)
        tasks = np.repeat(np.arange(len(blocks)), [len(blk) for blk in blocks])
        return teams, tasks, self.labels(teams, tasks)

    def valid_share(self) -> np.ndarray:
        """(M,) share of each task's space that is valid."""
        _, tasks, valid = self._entire
        return np.bincount(tasks, weights=valid, minlength=len(self.spaces)) / np.bincount(tasks)

    def space_sizes(self) -> np.ndarray:
        """(M,) configuration-space size of each task."""
        return np.bincount(self._entire[1], minlength=len(self.spaces))


def make_ground_truth(case: int | CaseSpec, rng: np.random.Generator) -> GroundTruth:
    """Draw a ground truth for a case of the paper's Table (see the module docstring for the rule).

    Parameters
    ----------
    case : int or CaseSpec
        A key of `CASES`, or a spec of one's own.
    rng : numpy.random.Generator
        Every random draw (relevant types, patterns, values, thresholds).

    Returns
    -------
    GroundTruth

    Raises
    ------
    DataError
        When the case is unknown, or a spec's relevant types disagree with its task and type
        counts.

    Examples
    --------
    >>> import numpy as np
    >>> truth = make_ground_truth(0, np.random.default_rng(0))
    >>> truth.A.shape, truth.b.shape, (truth.A > 0).sum(axis=1).tolist()
    ((8, 6), (8, 8), [3, 2, 3, 3, 3, 2, 2, 2])
    >>> truth.valid_share().round(2).tolist()
    [0.44, 0.49, 0.56, 0.35, 0.64, 0.33, 0.47, 0.45]
    """
    if isinstance(case, int) and case not in CASES:
        raise DataError(f"unknown case {case}; known: {sorted(CASES)}")
    spec = CASES[case] if isinstance(case, int) else case
    relevant = _relevant_types(spec, rng)
    spaces = [TeamSpace((spec.n_s,) * spec.n_types, tuple(row)) for row in relevant]
    truth_a = _capabilities(spec, rng)
    required = _requirement_pattern(spec, truth_a > 0, relevant, rng)
    truth_b = np.zeros((spec.n_capabilities, spec.n_tasks))
    for task, space in enumerate(spaces):
        teams = space.enumerate()
        truth_b[:, task] = _thresholds(teams @ truth_a.T, required[:, task], rng)
    return GroundTruth(spec, truth_a, truth_b, spaces)


def _relevant_types(spec: CaseSpec, rng: np.random.Generator) -> np.ndarray:
    """(M, K) bool: which agent types each task involves."""
    sizes = rng.permutation(spec.type_counts())
    if len(sizes) != spec.n_tasks or sizes.max() > spec.n_types:
        raise DataError(
            f"case {spec.case}: relevant_types gives {len(sizes)} tasks, "
            f"expected {spec.n_tasks} with at most {spec.n_types} types"
        )
    relevant = np.zeros((spec.n_tasks, spec.n_types), dtype=bool)
    for task, size in enumerate(sizes):
        relevant[task, rng.choice(spec.n_types, size=size, replace=False)] = True
    return relevant


def _capabilities(spec: CaseSpec, rng: np.random.Generator) -> np.ndarray:
    """A^g: 2-3 holders per capability, every type holds one, U(0.2, 1) values, rows sum to 1."""
    pattern = np.zeros((spec.n_capabilities, spec.n_types), dtype=bool)
    for cap in range(spec.n_capabilities):
        holders = int(rng.integers(HOLDERS_PER_CAPABILITY[0], HOLDERS_PER_CAPABILITY[1] + 1))
        pattern[cap, rng.choice(spec.n_types, size=min(holders, spec.n_types), replace=False)] = True
    for agent in np.flatnonzero(~pattern.any(axis=0)):
        pattern[rng.integers(spec.n_capabilities), agent] = True
    values = np.where(pattern, rng.uniform(*CAPABILITY_RANGE, size=pattern.shape), 0.0)
    return values / values.sum(axis=1, keepdims=True)


def _requirement_pattern(
    spec: CaseSpec, pattern: np.ndarray, relevant: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """(C, M) bool: each task requires 2-3 capabilities its relevant types can provide."""
    required = np.zeros((spec.n_capabilities, spec.n_tasks), dtype=bool)
    for task in range(spec.n_tasks):
        usable = np.flatnonzero((pattern & relevant[task]).any(axis=1))
        count = int(rng.integers(REQUIREMENTS_PER_TASK[0], REQUIREMENTS_PER_TASK[1] + 1))
        required[rng.choice(usable, size=min(count, len(usable)), replace=False), task] = True
    return required


def _thresholds(team_totals: np.ndarray, required: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """b^g of one task from its teams' (n, C) totals: each requirement keeps a share s^(1/r) of the
    still-valid teams."""
    target = rng.uniform(*VALID_SHARE_RANGE)
    caps = rng.permutation(np.flatnonzero(required))
    keep = target ** (1.0 / max(len(caps), 1))
    thresholds = np.zeros(team_totals.shape[1])
    still_valid = np.ones(len(team_totals), dtype=bool)
    for cap in caps:
        totals = team_totals[:, cap]
        values = np.sort(totals[still_valid])[::-1]
        cut = values[max(int(np.ceil(keep * len(values))) - 1, 0)]
        smallest_positive = totals[totals > 0].min()
        thresholds[cap] = max(cut, smallest_positive)
        still_valid &= totals >= thresholds[cap]
    return thresholds


def flip_pattern(
    mask: np.ndarray, share: float, rng: np.random.Generator, keep_rows_nonempty: bool = False
) -> np.ndarray:
    """A copy of `mask` with round(share * size) entries flipped, chosen uniformly at random.

    Every entry is eligible, except (with keep_rows_nonempty) one whose flip would leave its row all
    False: for the A pattern that would make the capability's LP infeasible (sum_k a_ck = 1), so such
    an entry is skipped and the next random entry is flipped instead.

    Parameters
    ----------
    mask : bool array-like
        The pattern.
    share : float
        Share of the entries to flip, in [0, 1].
    rng : numpy.random.Generator
        Chooses the entries.
    keep_rows_nonempty : bool, default False
        Never empty a row (see above).

    Returns
    -------
    bool array
        The flipped copy.

    Raises
    ------
    DataError
        When `share` is outside [0, 1].

    Examples
    --------
    >>> import numpy as np
    >>> mask = np.array([[True, False, True], [False, True, False]])
    >>> flip_pattern(mask, 0.5, np.random.default_rng(0)).astype(int).tolist()
    [[1, 0, 0], [1, 1, 1]]
    """
    if not 0 <= share <= 1:
        raise DataError(f"share must be in [0, 1], got {share}")
    flipped = np.asarray(mask, dtype=bool).copy()
    wanted = round(share * flipped.size)
    done = 0
    for flat in rng.permutation(flipped.size):
        if done == wanted:
            break
        row, col = np.unravel_index(flat, flipped.shape)
        if keep_rows_nonempty and flipped[row, col] and flipped[row].sum() == 1:
            continue
        flipped[row, col] = ~flipped[row, col]
        done += 1
    return flipped

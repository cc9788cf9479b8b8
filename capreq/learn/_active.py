"""Active team selection in the ask/tell style: which teams to try next, and what their labels imply.

Validity is monotone in agent counts (capabilities are non-negative and add up), so within a task a
team at or above a valid team is valid and one at or below an invalid team is invalid. Beyond that,
the version space (capreq.learn._version_space: the models consistent with the certain labels, per
capability) decides more teams: every consistent model gives them the same label. Such teams are
*implied* and never asked. The sampler draws undecided teams with probability proportional to how
evenly the consistent models split on them (other queries: ``ActiveSampler(query=...)``), in
antichain batches spread over the tasks by how undecided each still is. A label told as uncertain
(few trials, a split vote) trains the learner but implies nothing, and is asked again first."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from capreq.errors import DataError, NotFittedError
from capreq.learn._learner import CapabilityLearner
from capreq.learn._samples import bool_matrix
from capreq.learn._version_space import VersionSpace
from capreq.learn.negatives._dominance import dominates_any
from capreq.space import TeamSpace

UNKNOWN, TOLD, IMPLIED, TENTATIVE = 0, 1, 2, 3  # a team's state in its task's space
QUERIES = ("proportional", "disagreement", "range", "centre")  # ActiveSampler(query=...)
SPLIT_QUERIES = ("range", "centre")  # the queries whose ties go to the better lattice split


class _GridIndex:
    """A team's row in its task's enumeration, read off a dense grid over the allowed types (a dict
    of every team's tuple costs about a second on 40 spaces of 7775 teams)."""

    def __init__(self, teams: np.ndarray, axes: np.ndarray, shape: tuple[int, ...]) -> None:
        """Number every team's cell."""
        self.axes, self.n_types = axes, teams.shape[1]
        self.row = np.full(int(np.prod(shape, dtype=np.int64)), -1, dtype=np.int64)
        self.shape = np.asarray(shape, dtype=np.int64)
        # row-major strides: (s1 * ... * sk, ..., sk, 1); none without allowed types
        self.strides = np.r_[np.cumprod(self.shape[::-1])[::-1][1:], 1] if len(shape) else self.shape
        self.row[self._cell(teams[:, axes])] = np.arange(len(teams))

    def _cell(self, counts: np.ndarray) -> np.ndarray:
        """Flat grid cells of (n, len(axes)) counts on the allowed types."""
        return np.asarray(counts @ self.strides, dtype=np.int64).reshape(-1)

    def get(self, team: Sequence[int]) -> int | None:
        """The team's row, or None when it is not in the space."""
        y = np.asarray(team, dtype=np.int64).reshape(-1)
        if len(y) != self.n_types:
            return None
        on = y[self.axes]
        if np.delete(y, self.axes).any() or (on < 0).any() or (on >= self.shape).any():
            return None
        i = int(self.row[self._cell(on[None, :])[0]])
        return None if i < 0 else i

    def __getitem__(self, team: Sequence[int]) -> int:
        """The team's row (KeyError when it is not in the space)."""
        i = self.get(team)
        if i is None:
            raise KeyError(tuple(team))
        return i


class _TaskLattice:
    """One task's space on a dense grid over its allowed types: states, labels and dominance counts."""

    def __init__(self, space: TeamSpace) -> None:
        self.teams = space.enumerate()
        self.axes = np.flatnonzero(np.asarray(space.max_per_type) > 0)
        self.shape = tuple(int(space.max_per_type[k]) + 1 for k in self.axes)
        self.cells = tuple(self.teams[:, self.axes].T)
        self.index = _GridIndex(self.teams, self.axes, self.shape)
        self.state = np.full(len(self.teams), UNKNOWN, dtype=np.int8)
        self.label = np.zeros(len(self.teams), dtype=bool)

    def undecided(self) -> np.ndarray:
        """Teams neither told with certainty nor implied (tentative ones included)."""
        return (self.state == UNKNOWN) | (self.state == TENTATIVE)

    def imply(self) -> None:
        """Label by dominance every unknown team above a certain valid or below a certain invalid one."""
        told = self.state == TOLD
        above = dominates_any(self.teams, self.teams[told & self.label])
        below = dominates_any(-self.teams, -self.teams[told & ~self.label])
        if np.any(above & below & told):
            bad = self.teams[above & below & told][0].tolist()
            raise DataError(
                f"labels contradict monotonicity at team {bad}: "
                "it lies above a valid and below an invalid team"
            )
        free = self.state != TOLD
        for mask, value in ((above, True), (below, False)):
            hit = free & mask
            self.state[hit], self.label[hit] = IMPLIED, value

    def split_scores(self) -> np.ndarray:
        """min(undecided teams at or above, undecided teams at or below) of each team (0 if decided)."""
        grid = np.zeros(self.shape, dtype=np.int64)
        undecided = self.undecided()
        grid[tuple(c[undecided] for c in self.cells)] = 1
        up, down = grid.copy(), grid.copy()
        for axis in range(grid.ndim):
            up = np.flip(np.cumsum(np.flip(up, axis), axis), axis)
            down = np.cumsum(down, axis)
        score = np.minimum(up[self.cells], down[self.cells])
        return np.where(undecided, score, 0)


class ActiveSampler:
    """Choose the teams to try next (ask), take their labels (tell), learn A and b as it goes.

    Parameters
    ----------
    spaces : sequence of TeamSpace
        One configuration space per task (columns of `requirement_mask`), same agent types.
    capability_mask : (C, K) bool array
        Which agent types may hold each capability.
    requirement_mask : (C, M) bool array
        Which capabilities each task may require.
    seed : int, default 0
        Breaks ties between equally good queries (a `numpy.random.Generator` is made from it).
    query : {"proportional", "disagreement", "range", "centre"}, default "proportional"
        How a task's next team is chosen among its undecided ones, all by the "range" score: per
        open requirement the share of the range of ``a_c . y - b_c`` above 0 over the consistent
        models, multiplied over requirements (p), and ``min(p, 1 - p)``. "proportional": drawn with
        probability proportional to that score, so the most evenly split teams are the likeliest
        picks yet the whole uncertain region gets some (a learner fitted only on the most evenly
        split teams, which cluster near one face of the boundary, stays loose elsewhere);
        "disagreement": uniformly among the more uncertain half; "range": the highest score (ties
        to the team whose label decides most of the lattice); "centre": smallest margin under the
        centre model (the Chebyshev centre of each requirement's version space).
    use_negatives : bool, default True
        Fit the learner with the invalid teams too (`CapabilityLearner(use_negatives=...)`).
    learner_options : dict, optional
        Further keyword options of `CapabilityLearner` (alpha_b, alpha_a, negative_options, ...).

    Attributes
    ----------
    done_ : bool
        True once every team of every space is told (with certainty) or implied.
    n_told_ : int
        Labelled teams so far (certain and tentative, each team once).
    learner_ : CapabilityLearner or None
        The learner fitted on the told labels (None before any task has a valid team); tasks with no
        valid team yet are fitted without requirements and predicted by dominance only.
    n_implied_ : int
        Teams whose label the certain labels imply (dominance or the version space).

    Examples
    --------
    >>> import numpy as np
    >>> from capreq.space import TeamSpace
    >>> truth = lambda teams: teams.sum(axis=1) >= 3  # a team needs 3 robots, whatever their types
    >>> sampler = ActiveSampler([TeamSpace((3, 3))], np.ones((1, 2), bool), np.ones((1, 1), bool))
    >>> while not sampler.done_:
    ...     tasks, teams = sampler.ask(2)
    ...     sampler = sampler.tell(tasks, teams, truth(teams))
    >>> sampler.n_told_ < 15, sampler.predict(np.array([[2, 1], [1, 1]]), np.array([0, 0])).tolist()
    (True, [True, False])
    """

    def __init__(
        self,
        spaces: Sequence[TeamSpace],
        capability_mask: np.ndarray,
        requirement_mask: np.ndarray,
        *,
        seed: int = 0,
        query: str = "proportional",
        use_negatives: bool = True,
        learner_options: dict | None = None,
    ) -> None:
        """Store the spaces, patterns and options; the lattices are built on the first call."""
        self.spaces = spaces
        self.capability_mask = capability_mask
        self.requirement_mask = requirement_mask
        self.seed = seed
        self.query = query
        self.use_negatives = use_negatives
        self.learner_options = learner_options

    # ---------------------------------------------------------------- state
    def _lattices(self) -> list[_TaskLattice]:
        """The per-task lattices (built once, with the checks)."""
        if not hasattr(self, "_tasks"):
            cap = bool_matrix(self.capability_mask, "capability_mask")
            req = bool_matrix(self.requirement_mask, "requirement_mask")
            if req.shape[1] != len(self.spaces) or cap.shape[0] != req.shape[0]:
                raise DataError(
                    f"{len(self.spaces)} spaces, requirement_mask {req.shape}, capability_mask {cap.shape}: "
                    "one space per task (requirement_mask column) and one row per capability in both"
                )
            if any(space.n_types != cap.shape[1] for space in self.spaces):
                raise DataError(f"every space must have {cap.shape[1]} agent types (capability_mask columns)")
            if self.query not in QUERIES:
                raise DataError(f"query must be one of {', '.join(QUERIES)}, got {self.query!r}")
            self._cap, self._req = cap, req
            self._tasks = [_TaskLattice(space) for space in self.spaces]
            self._rng = np.random.default_rng(self.seed)
            self._learner: CapabilityLearner | None = None
            self._stale = False  # labels told since the learner was last fitted
            # only the centre query reads the Chebyshev centres: the others skip most of their LPs
            self._space = VersionSpace(
                [t.teams for t in self._tasks], cap, req, chebyshev_centres=self.query == "centre"
            )
            self._space_stale = True  # no ranges yet: the first ask or tell computes them
        return self._tasks

    @property
    def n_told_(self) -> int:
        """Labelled teams so far (certain and tentative, each team once)."""
        return int(sum(np.sum((t.state == TOLD) | (t.state == TENTATIVE)) for t in self._lattices()))

    @property
    def n_implied_(self) -> int:
        """Teams whose label the certain labels imply (dominance or the version space)."""
        return int(sum(np.sum(t.state == IMPLIED) for t in self._lattices()))

    @property
    def done_(self) -> bool:
        """True once every team of every space is told (with certainty) or implied."""
        return not any(t.undecided().any() for t in self._lattices())

    @property
    def learner_(self) -> CapabilityLearner | None:
        """The learner fitted on the told labels (None before any task has a valid team).

        Fitted here, when first used after a `tell`: asking and implying do not need it (the
        pipeline's rounds and the label table's implied counts never read it)."""
        self._lattices()
        if self._stale:
            self._fit()
            self._stale = False
        return self._learner

    # ---------------------------------------------------------------- ask
    def ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The next teams to try: (n,) task indices and (n, K) counts (fewer when few are left).

        Tentative teams come first (they need more trials). The rest go to the tasks in proportion
        to how undecided their version space still is (the summed uncertainty of their undecided
        teams), and within a task to an undecided team chosen by `query` (by default drawn with
        probability proportional to how evenly the consistent models split on it). Never a team
        told with certainty or implied, never twice in a batch, and no two comparable teams of a
        task in one batch (one's label could decide the other).
        """
        tasks = self._lattices()
        if n < 1:
            raise DataError(f"ask(n): n must be >= 1, got {n}")
        chosen: list[tuple[int, int]] = []
        for task, lattice in enumerate(tasks):
            for i in np.flatnonzero(lattice.state == TENTATIVE)[: n - len(chosen)]:
                chosen.append((task, int(i)))
        if self._space_stale:  # a fresh sampler asked before any tell
            self._space.update([t.state == TOLD for t in tasks], [t.label for t in tasks])
            self._space_stale = False
        scores = [self._scores(task) for task in range(len(tasks))]
        undecided = [lat.undecided() for lat in tasks]  # neither changes within a batch
        weights = np.array([float(np.sum(s[u])) for s, u in zip(scores, undecided, strict=True)])
        picks = np.zeros(len(tasks))
        splits: dict[int, np.ndarray] = {}
        blocked = [np.zeros(len(lattice.teams), dtype=bool) for lattice in tasks]
        for task, i in chosen:
            blocked[task][i] = True
        open_ = [u & ~b for u, b in zip(undecided, blocked, strict=True)]
        has_open = np.array([o.any() for o in open_])
        while len(chosen) < n and has_open.any():
            task = int(np.argmax(np.where(has_open, weights / (picks + 1), -np.inf)))
            if task not in splits and self.query in SPLIT_QUERIES:  # only their ties need it
                splits[task] = tasks[task].split_scores()
            pick = self._pick(scores[task], splits.get(task), open_[task])
            chosen.append((task, pick))
            picks[task] += 1
            lattice = tasks[task]
            team = lattice.teams[pick]
            comparable = np.all(lattice.teams >= team, axis=1) | np.all(lattice.teams <= team, axis=1)
            blocked[task] |= comparable
            if not (undecided[task] & ~blocked[task]).any():
                blocked[task] = np.zeros_like(blocked[task])
                blocked[task][[i for t, i in chosen if t == task]] = True
            open_[task] = undecided[task] & ~blocked[task]  # only the picked task's open teams change
            has_open[task] = open_[task].any()
        task_idx = np.array([t for t, _ in chosen], dtype=np.int64)
        teams = np.array([tasks[t].teams[i] for t, i in chosen], dtype=np.int64).reshape(
            len(chosen), self._cap.shape[1]
        )
        return task_idx, teams

    def _scores(self, task: int) -> np.ndarray:
        """How much the consistent models disagree on each team of a task (higher: ask sooner)."""
        space = self._space
        if self.query == "centre":
            margin = space.centre_margin(task)
            scale = float(np.nanmax(np.abs(margin[np.isfinite(margin)]), initial=1.0)) or 1.0
            return np.where(np.isfinite(margin), 1.0 - np.minimum(np.abs(margin) / scale, 1.0), 0.5)
        p = space.p_valid(task)
        return np.minimum(p, 1.0 - p)

    def _pick(self, score: np.ndarray, split: np.ndarray | None, open_: np.ndarray) -> int:
        """One open team of a task, by `query`.

        "proportional": drawn with probability proportional to its score (the undecided teams the
        consistent models split on evenly most often, every uncertain one sometimes); uniform when
        no open team has a score. "disagreement": uniformly among the open teams scoring at least
        their median. "range" and "centre": the highest score, ties to the better lattice `split`,
        then at random."""
        if self.query == "proportional":
            weight = np.where(open_, score, 0.0)
            if not weight.sum() > 0:
                weight = open_.astype(float)
            return int(self._rng.choice(len(weight), p=weight / weight.sum()))
        key = np.where(open_, score, -np.inf)
        if self.query == "disagreement":
            return int(self._rng.choice(np.flatnonzero(key >= np.median(score[open_]))))
        best = np.flatnonzero(key >= key.max() - 1e-12)
        if split is not None:
            best = best[split[best] == split[best].max()]
        return int(self._rng.choice(best))

    # ---------------------------------------------------------------- tell
    def tell(
        self, tasks: np.ndarray, teams: np.ndarray, valid: np.ndarray, certain: np.ndarray | None = None
    ) -> ActiveSampler:
        """Record labels and imply what they imply (dominance, the version space); the learner is
        refitted when next used.

        Parameters
        ----------
        tasks : (n,) int array
            Task indices.
        teams : (n, K) int array
            Teams of those tasks' spaces.
        valid : (n,) bool array
            Their labels.
        certain : (n,) bool array, optional
            False for a label from few trials or a split vote: it trains the learner but implies
            nothing, and `ask` returns the team again. Default: every label is certain.

        Raises
        ------
        DataError
            When a team is not in its task's space, the arrays disagree in length, or a certain label
            contradicts monotonicity (a valid team below an invalid one of the same task).
        """
        lattices = self._lattices()
        tasks = np.asarray(tasks, dtype=np.int64).reshape(-1)
        teams = np.asarray(teams, dtype=np.int64).reshape(len(tasks), -1)
        valid = np.asarray(valid, dtype=bool).reshape(-1)
        certain = np.ones(len(tasks), dtype=bool) if certain is None else np.asarray(certain, dtype=bool)
        if not len(valid) == len(certain) == len(tasks):
            raise DataError(f"tell: {len(tasks)} tasks, {len(valid)} labels, {len(certain)} certain flags")
        for task, team, label, sure in zip(tasks, teams, valid, certain, strict=True):
            if not 0 <= task < len(lattices):
                raise DataError(f"tell: task index {task} out of range (0..{len(lattices) - 1})")
            i = lattices[task].index.get(tuple(team.tolist()))
            if i is None:
                raise DataError(f"tell: team {team.tolist()} is not in the space of task {task}")
            lattice = lattices[task]
            if lattice.state[i] == TOLD and sure and lattice.label[i] != label:
                raise DataError(
                    f"tell: team {team.tolist()} of task {task} was told {bool(lattice.label[i])} before"
                )
            lattice.state[i] = TOLD if sure else TENTATIVE
            lattice.label[i] = label
        for touched in set(tasks.tolist()):
            lattices[touched].imply()
        self._imply_by_version_space()
        self._stale = True
        return self

    def _imply_by_version_space(self) -> None:
        """Label every undecided team that all models consistent with the certain labels agree on."""
        lattices = self._tasks
        self._space.update([t.state == TOLD for t in lattices], [t.label for t in lattices])
        self._space_stale = False
        surely_valid, surely_invalid = self._space.implied()
        for lattice, valid, invalid in zip(lattices, surely_valid, surely_invalid, strict=True):
            free = lattice.state != TOLD
            for mask, value in ((valid, True), (invalid, False)):
                hit = free & mask
                lattice.state[hit], lattice.label[hit] = IMPLIED, value

    def _fit(self) -> None:
        """Refit the learner on every told label (tasks without a valid team: no requirements yet)."""
        teams, tasks, valid = self.training_set()
        has_valid = np.bincount(tasks[valid], minlength=len(self._tasks)) > 0
        self._fit_mask = self._req & has_valid[None, :]
        if not has_valid.any():
            self._learner = None
            return
        options = dict(self.learner_options or {})
        options.setdefault("use_negatives", self.use_negatives)
        self._learner = CapabilityLearner(self._cap, self._fit_mask, **options).fit(teams, tasks, valid)
        self._has_valid = has_valid

    def training_set(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(teams, tasks, valid) of every told team (certain and tentative), task by task."""
        lattices = self._lattices()
        blocks = []
        for task, lattice in enumerate(lattices):
            told = np.flatnonzero((lattice.state == TOLD) | (lattice.state == TENTATIVE))
            blocks.append((lattice.teams[told], np.full(len(told), task), lattice.label[told]))
        teams = np.concatenate([b[0] for b in blocks]).reshape(-1, self._cap.shape[1])
        return (
            teams,
            np.concatenate([b[1] for b in blocks]).astype(np.int64),
            np.concatenate([b[2] for b in blocks]),
        )

    def implied_masks(self) -> list[np.ndarray]:
        """Per task, which teams of its space (in ``space.enumerate()`` order) are implied."""
        return [lat.state == IMPLIED for lat in self._lattices()]

    def implied_labels(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(teams, tasks, valid) of every implied team, task by task."""
        lattices = self._lattices()
        blocks = [
            (
                lat.teams[lat.state == IMPLIED],
                np.full(int(np.sum(lat.state == IMPLIED)), task),
                lat.label[lat.state == IMPLIED],
            )
            for task, lat in enumerate(lattices)
        ]
        return (
            np.concatenate([b[0] for b in blocks]).reshape(-1, self._cap.shape[1]),
            np.concatenate([b[1] for b in blocks]).astype(np.int64),
            np.concatenate([b[2] for b in blocks]).astype(bool),
        )

    # ---------------------------------------------------------------- predict
    def predict(self, teams: np.ndarray, tasks: np.ndarray) -> np.ndarray:
        """(n,) bool: the told label, else the implied label, else the learned model's.

        A team of a task with no valid team told yet, and not implied, is predicted invalid.
        """
        lattices = self._lattices()
        teams = np.asarray(teams, dtype=np.int64)
        tasks = np.asarray(tasks, dtype=np.int64)
        if self.learner_ is None and not any((lat.state != UNKNOWN).any() for lat in lattices):
            raise NotFittedError("ActiveSampler has no labels yet: call tell first")
        out = np.zeros(len(tasks), dtype=bool)
        if self.learner_ is not None:
            out = self.learner_.predict(teams, tasks) & self._has_valid[tasks]
        for n, (task, team) in enumerate(zip(tasks.tolist(), teams.tolist(), strict=True)):
            i = lattices[task].index.get(tuple(team))
            if i is not None and lattices[task].state[i] in (TOLD, IMPLIED, TENTATIVE):
                out[n] = lattices[task].label[i]
        return out

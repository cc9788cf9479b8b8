"""The version space of A, b given labelled teams: what every consistent model agrees on.

A model (A, b) is consistent with the certain labels when every valid team y of task i has
``a_c . y >= b_ci`` for every capability c the task requires, and every invalid team fails at least
one of them (rows of A are non-negative on their pattern and sum to 1, b >= 0). The "fails at least
one" is a disjunction; dropping it where it cannot be resolved gives a *relaxation*: a convex set per
capability that contains every consistent model. What holds on the relaxation holds on the version
space, so labels read off it are sound (never wrong for a model of this form).

Per capability c (support S, the types that may hold it), the relaxation keeps:

- every valid team of every task requiring c: ``b_ci <= a_c . y``;
- an invalid team of task i only when c is the one requirement it can fail: the task requires c
  alone, or every other requirement of the task is already certain to hold for that team (found by
  the previous pass; passes repeat until no invalid team becomes usable);
- per task i, the projection onto a: ``a_c . y- <= a_c . y+`` for each usable invalid y- and valid
  y+ of task i (the b_ci between them must exist).

For one (c, task m) that set, projected onto (a_c, b_cm), is a polytope of dimension |S| (a_c lives
on a simplex). Its vertices give the exact range [lo, hi] of ``a_c . y - b_cm`` over the relaxation
for every team y of the task at once: lo >= 0 means y surely holds c, hi < 0 that y surely fails it.
A team that surely holds every requirement of its task is implied valid; one that surely fails one
is implied invalid. For a single-capability task with no other task sharing the capability, the
relaxation is the version space itself, so these labels are exactly the implied ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from capreq.learn.negatives._dominance import dominates_any

TIE = 1e-7  # a team this close to its largest value 0 is checked for strict feasibility
EPS = 1e-9  # numerical slack of "surely holds" / "surely fails" (vertex coordinates from Qhull)
MAX_PASSES = 6  # passes that make further invalid teams of multi-capability tasks usable
INTERIOR = 1e-4  # how far inside every halfspace an earlier polytope's point must be to serve again

Projected = tuple[np.ndarray, np.ndarray]  # (g, y_last) of teams on a capability's support


@dataclass
class CapabilityRange:
    """The range of ``a_c . y - b_cm`` over the relaxation, for every team of task m.

    Attributes
    ----------
    lo, hi : (n,) float arrays
        Smallest and largest value over the relaxation (NaN when the polytope is empty or flat:
        then nothing is known).
    centre : (n,) float array
        The value at the polytope's Chebyshev centre (the centre model of (c, m)); with
        ``VersionSpace(chebyshev_centres=False)`` at an interior point.
    """

    lo: np.ndarray
    hi: np.ndarray
    centre: np.ndarray


def _pareto(teams: np.ndarray, minimal: bool) -> np.ndarray:
    """The distinct Pareto-minimal (or maximal) rows (one pairwise comparison: the told teams of a
    task are few, at most some hundreds)."""
    if len(teams) == 0:
        return teams
    rows = np.unique(teams, axis=0)
    signed = rows if minimal else -rows
    # below[j, i]: row j <= row i everywhere; distinct rows, so j != i is then < somewhere
    below = np.all(signed[:, None, :] <= signed[None, :, :], axis=2)
    np.fill_diagonal(below, False)
    return rows[~below.any(axis=0)]


def _chebyshev(halfspaces: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Centre and radius of the largest ball in {x: H[:, :-1] x + H[:, -1] <= 0} (None: empty)."""
    # scipy.optimize costs a noticeable part of a second to import; only the version space needs it
    from scipy.optimize import linprog

    normal, offset = halfspaces[:, :-1], halfspaces[:, -1]
    d = normal.shape[1]
    norms = np.linalg.norm(normal, axis=1)
    res = linprog(
        np.r_[np.zeros(d), -1.0],
        A_ub=np.c_[normal, norms],
        b_ub=-offset,
        bounds=[(None, None)] * d + [(0.0, None)],
        method="highs",
    )
    if res.status != 0 or res.x[-1] <= EPS:
        return None
    return res.x[:d], float(res.x[-1])


def _interior(halfspaces: np.ndarray, hint: np.ndarray | None) -> np.ndarray | None:
    """A point strictly inside {x: H[:, :-1] x + H[:, -1] <= 0} (unit normals): `hint` when it lies
    at least INTERIOR inside every halfspace (a ball that large fits, so the polytope is neither
    empty nor flat; no LP), else the Chebyshev centre (None: empty or flat)."""
    fits = hint is not None and len(hint) == halfspaces.shape[1] - 1
    if fits and float(np.min(-(halfspaces[:, :-1] @ hint + halfspaces[:, -1]))) >= INTERIOR:
        return hint
    found = _chebyshev(halfspaces)
    return None if found is None else found[0]


def _vertices(halfspaces: np.ndarray, hint: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """The vertices of a bounded polytope and the interior point Qhull started from (None: empty or
    flat): `hint` if it is well inside, else the Chebyshev centre."""
    # scipy.spatial (Qhull) is heavy to import and only the version space needs it
    from scipy.spatial import HalfspaceIntersection, QhullError

    centre = _interior(halfspaces, hint)
    if centre is None:
        return None
    if halfspaces.shape[1] == 2:  # one dimension: an interval
        h, off = halfspaces[:, 0], halfspaces[:, 1]
        lo = np.max(-off[h < 0] / h[h < 0])
        hi = np.min(-off[h > 0] / h[h > 0])
        return np.array([[lo], [hi]]), centre
    try:
        return HalfspaceIntersection(halfspaces, centre).intersections, centre
    except QhullError:  # degenerate numerics: claim nothing (sound)
        return None


def _fail_strictly(
    values: np.ndarray, vertices: np.ndarray, negative: Projected, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Teams whose largest value 0 is reached only where some invalid team is tight too.

    The relaxation is closed (``b >= a . y-``) but an invalid team y- needs ``a . y- < b``. A team y
    with largest value 0 holds c only on the face F = {value(y) = 0}, the hull of the vertices where
    its value is 0. F has a point with every invalid team strictly below b exactly when, for each
    invalid team alone, some vertex of F has it strictly below (F is convex: the mean of those
    vertices has them all strictly below). So y surely fails when one invalid team is tight on every
    vertex of F.

    Parameters
    ----------
    values : (n, V) float array
        Each team's value ``a . y - b`` at each vertex.
    vertices : (V, d + 1) float array
        The polytope's vertices (â, b).
    negative : (g, y_last) of the usable invalid teams
    lo, hi : (n,) float arrays
        Each team's smallest and largest value.

    Returns
    -------
    (n,) bool array
    """
    d = vertices.shape[1] - 1
    g, last = negative
    slack = last[:, None] + g @ vertices[:, :d].T - vertices[None, :, d]  # (n_neg, V), <= 0
    loose = (slack < -EPS).astype(float)
    ties = np.flatnonzero((np.abs(hi) <= TIE) & (lo < -EPS))
    out = np.zeros(len(values), dtype=bool)
    if len(ties) == 0:
        return out
    face = (values[ties] >= -TIE).astype(float)  # (n_ties, V): the vertices of each team's face F
    out[ties] = np.any(loose @ face.T < 0.5, axis=0)  # some invalid team tight on all of F
    return out


def _unique_rows(halfspaces: np.ndarray) -> np.ndarray:
    """Halfspaces scaled to unit normals, duplicates dropped."""
    norms = np.linalg.norm(halfspaces[:, :-1], axis=1)
    keep = norms > 1e-12
    scaled = halfspaces[keep] / norms[keep, None]
    return np.unique(np.round(scaled, 12), axis=0)


def _a_polytope(support_size: int, pairs: list[tuple[Projected, Projected]]) -> np.ndarray:
    """Halfspaces in â (|S| - 1 dims) of the simplex and of every (invalid, valid) pair of a task."""
    d = support_size - 1
    rows = [np.c_[-np.eye(d), np.zeros(d)], np.r_[np.ones(d), -1.0][None, :]]
    for valid, invalid in pairs:
        gv, lv = valid
        gi, li = invalid
        # a . y- <= a . y+  <=>  (g- - g+) . â + (l- - l+) <= 0
        normal = gi[:, None, :] - gv[None, :, :]
        offset = li[:, None] - lv[None, :]
        rows.append(np.c_[normal.reshape(-1, d), offset.reshape(-1)])
    return _unique_rows(np.concatenate(rows))


def _facets(halfspaces: np.ndarray) -> np.ndarray:
    """The non-redundant halfspaces of a polytope (all of them when it cannot be built)."""
    if halfspaces.shape[1] < 3 or len(halfspaces) <= 3 * halfspaces.shape[1]:
        return halfspaces
    # scipy.spatial (Qhull) is heavy to import and only the version space needs it
    from scipy.spatial import HalfspaceIntersection, QhullError

    found = _chebyshev(halfspaces)
    if found is None:
        return halfspaces
    try:
        hull = HalfspaceIntersection(halfspaces, found[0])
    except QhullError:
        return halfspaces
    return halfspaces[np.unique(np.concatenate([np.asarray(v) for v in hull.dual_facets]))]


class VersionSpace:
    """Sound implied labels and per-team uncertainty from the certain labels, task by task.

    Parameters
    ----------
    task_teams : sequence of (n_m, K) int arrays
        Every team of each task's space.
    capability_mask : (C, K) bool array
    requirement_mask : (C, M) bool array
    chebyshev_centres : bool, default True
        Give every range its value at the polytope's Chebyshev centre (an LP per polytope). False:
        the value at the interior point Qhull started from, which is the previous polytope's point
        when that is still well inside (labels only cut the polytope), so most updates need no LP.
        Only the centre query reads the centre.

    Examples
    --------
    One task, one capability both types may hold; [0, 3] and [3, 0] are valid, [1, 1] is not. No
    told valid team lies below [1, 2], [2, 1] or [2, 2], yet every consistent model makes them valid:

    >>> import numpy as np
    >>> teams = np.array([[a, b] for a in range(4) for b in range(4)][1:])
    >>> vs = VersionSpace([teams], np.ones((1, 2), bool), np.ones((1, 1), bool))
    >>> told = np.array([t in ([0, 3], [3, 0], [1, 1]) for t in teams.tolist()])
    >>> valid = np.array([t != [1, 1] for t in teams.tolist()])
    >>> vs.update([told], [valid])
    >>> surely_valid, surely_invalid = vs.implied()
    >>> above = (teams[:, None, :] >= np.array([[0, 3], [3, 0]])[None]).all(axis=2).any(axis=1)
    >>> teams[surely_valid[0] & ~above].tolist(), teams[surely_invalid[0] & ~told].tolist()
    ([[1, 2], [2, 1], [2, 2]], [[0, 1], [1, 0]])
    """

    def __init__(
        self,
        task_teams: Sequence[np.ndarray],
        capability_mask: np.ndarray,
        requirement_mask: np.ndarray,
        chebyshev_centres: bool = True,
    ) -> None:
        """Store the spaces and patterns."""
        self.chebyshev_centres = chebyshev_centres
        self.task_teams = [np.asarray(t, dtype=np.int64) for t in task_teams]
        self.capability_mask = np.asarray(capability_mask, dtype=bool)
        self.requirement_mask = np.asarray(requirement_mask, dtype=bool)
        self.ranges: dict[tuple[int, int], CapabilityRange] = {}
        self._distinct: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._cache: dict[tuple[int, int], tuple[tuple, CapabilityRange, np.ndarray | None]] = {}

    def _on_support(self, c: int, m: int, support: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Task m's distinct teams on capability c's support and each team's row among them (cached:
        teams agreeing on the support share their values, so each distinct one is computed once)."""
        if (c, m) not in self._distinct:
            distinct, back = np.unique(self.task_teams[m][:, support], axis=0, return_inverse=True)
            self._distinct[(c, m)] = (distinct, back.reshape(-1))
        return self._distinct[(c, m)]

    def update(self, told: Sequence[np.ndarray], valid: Sequence[np.ndarray]) -> None:
        """Recompute every range from the certain labels: per task, a told mask and its labels."""
        n_tasks = len(self.task_teams)
        usable = [np.zeros((len(t), self.capability_mask.shape[0]), dtype=bool) for t in self.task_teams]
        for m in range(n_tasks):
            caps = np.flatnonzero(self.requirement_mask[:, m])
            if len(caps) == 1:
                usable[m][told[m] & ~valid[m], caps[0]] = True
        for _ in range(MAX_PASSES):
            self.ranges = {}
            for c in range(self.capability_mask.shape[0]):
                self._capability(c, told, valid, usable)
            if not self._more_usable(told, valid, usable):
                break

    def _more_usable(self, told: Sequence[np.ndarray], valid: Sequence[np.ndarray], usable: list) -> bool:
        """Mark invalid teams whose other requirements surely hold as usable; True when any changed."""
        changed = False
        for m in range(len(self.task_teams)):
            caps = np.flatnonzero(self.requirement_mask[:, m])
            if len(caps) < 2:
                continue
            invalid = told[m] & ~valid[m] & ~usable[m].any(axis=1)
            if not invalid.any():
                continue
            holds = np.stack([self.surely_holds(int(c), m) for c in caps], axis=1)[invalid]
            rows = np.flatnonzero(invalid)
            for j, row in enumerate(rows):
                open_ = np.flatnonzero(~holds[j])
                if len(open_) == 1:
                    usable[m][row, caps[open_[0]]] = True
                    changed = True
        return changed

    def _capability(
        self, c: int, told: Sequence[np.ndarray], valid: Sequence[np.ndarray], usable: list
    ) -> None:
        """The ranges of capability c for every task that requires it."""
        support = np.flatnonzero(self.capability_mask[c])
        tasks = [int(m) for m in np.flatnonzero(self.requirement_mask[c])]
        if len(support) == 0:
            return
        sides = {}
        for m in tasks:
            teams = self.task_teams[m]
            positive = _pareto(teams[told[m] & valid[m]][:, support], minimal=True)
            negative = _pareto(teams[usable[m][:, c]][:, support], minimal=False)
            sides[m] = (positive, negative)
        d = len(support) - 1
        if d > 0:
            pairs = [(_project_full(p), _project_full(n)) for p, n in sides.values() if len(p) and len(n)]
            a_side = _facets(_a_polytope(len(support), pairs))
        for m in tasks:
            positive, negative = sides[m]
            top = float(self.task_teams[m][:, support].max(initial=0)) + 1.0
            rows = [np.r_[np.zeros(d), -1.0, 0.0][None, :], np.r_[np.zeros(d), 1.0, -top][None, :]]
            if d > 0:
                rows.append(np.c_[a_side[:, :-1], np.zeros(len(a_side)), a_side[:, -1]])
            if len(positive):  # b <= a . y+  <=>  -g . â + b - l <= 0
                g, last = _project_full(positive)
                rows.append(np.c_[-g, np.ones(len(g)), -last])
            if len(negative):  # b >= a . y-  <=>  g . â - b + l <= 0
                g, last = _project_full(negative)
                rows.append(np.c_[g, -np.ones(len(g)), last])
            self.ranges[(c, m)] = self._cached_range(
                c, m, support, _unique_rows(np.concatenate(rows)), negative
            )
        self._positives = getattr(self, "_positives", {})
        for m in tasks:
            self._positives[(c, int(m))] = sides[m][0]

    def _cached_range(
        self, c: int, m: int, support: np.ndarray, halfspaces: np.ndarray, negative: np.ndarray
    ) -> CapabilityRange:
        """The range of (c, m), recomputed only when its polytope or usable invalid teams changed
        (most do not between passes, nor between rounds for tasks whose told teams did not change)."""
        key = (halfspaces.shape, halfspaces.tobytes(), negative.shape, negative.tobytes())
        cached = self._cache.get((c, m))
        if cached is not None and cached[0] == key:
            return cached[1]
        distinct, back = self._on_support(c, m, support)
        hint = None if cached is None or self.chebyshev_centres else cached[2]
        found, point = _range(halfspaces, distinct, negative, hint)
        result = CapabilityRange(found.lo[back], found.hi[back], found.centre[back])
        self._cache[(c, m)] = (key, result, point)
        return result

    def surely_holds(self, c: int, m: int) -> np.ndarray:
        """(n_m,) bool: teams of task m that meet requirement c in every model of the relaxation."""
        teams = self.task_teams[m][:, self.capability_mask[c]]
        positives = getattr(self, "_positives", {}).get((c, m))
        above = dominates_any(teams, positives) if positives is not None and len(positives) else False
        found = self.ranges.get((c, m))
        lo = found.lo if found is not None else np.full(len(teams), np.nan)
        return np.asarray(above | (lo >= -EPS))

    def surely_fails(self, c: int, m: int) -> np.ndarray:
        """(n_m,) bool: teams of task m that miss requirement c in every model of the relaxation."""
        found = self.ranges.get((c, m))
        if found is None:
            return np.zeros(len(self.task_teams[m]), dtype=bool)
        return np.asarray(found.hi < -EPS)

    def implied(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per task, (surely valid, surely invalid) masks over its teams (told teams included)."""
        valid, invalid = [], []
        for m, teams in enumerate(self.task_teams):
            caps = np.flatnonzero(self.requirement_mask[:, m])
            holds = np.ones(len(teams), dtype=bool)
            fails = np.zeros(len(teams), dtype=bool)
            for c in caps:
                holds &= self.surely_holds(int(c), m)
                fails |= self.surely_fails(int(c), m)
            valid.append(holds & ~fails)
            invalid.append(fails & ~holds)
        return valid, invalid

    def p_valid(self, m: int) -> np.ndarray:
        """(n_m,) a rough chance each team of task m is valid: per open requirement hi / (hi - lo)."""
        teams = self.task_teams[m]
        p = np.ones(len(teams))
        for c in np.flatnonzero(self.requirement_mask[:, m]):
            found = self.ranges.get((int(c), m))
            if found is None or np.isnan(found.lo).all():
                p *= 0.5
                continue
            width = np.maximum(found.hi - found.lo, 1e-12)
            share = np.clip(found.hi / width, 0.0, 1.0)
            p *= np.where(self.surely_holds(int(c), m), 1.0, share)
        return p

    def centre_margin(self, m: int) -> np.ndarray:
        """(n_m,) the centre models' margin min_c (a_c . y - b_cm) over task m's requirements."""
        teams = self.task_teams[m]
        margin = np.full(len(teams), np.inf)
        for c in np.flatnonzero(self.requirement_mask[:, m]):
            found = self.ranges.get((int(c), m))
            if found is not None and not np.isnan(found.centre).all():
                margin = np.minimum(margin, found.centre)
        return margin


def _range(
    halfspaces: np.ndarray, teams: np.ndarray, negative: np.ndarray, hint: np.ndarray | None = None
) -> tuple[CapabilityRange, np.ndarray | None]:
    """The range of ``a . y - b`` over the polytope `halfspaces` in (â, b) for each of `teams` (on
    the support), `negative` the usable invalid teams (all NaN when the polytope is empty or flat),
    and the interior point used (`hint` when it is well inside, else the Chebyshev centre)."""
    found = _vertices(halfspaces, hint)
    if found is None:
        nan = np.full(len(teams), np.nan)
        return CapabilityRange(nan, nan, nan), None
    vertices, centre = found
    d = vertices.shape[1] - 1
    g, last = _project_full(teams)
    values = last[:, None] + g @ vertices[:, :d].T - vertices[None, :, d]  # one product for all teams
    lo, hi = values.min(axis=1), values.max(axis=1)
    if len(negative):
        hi[_fail_strictly(values, vertices, _project_full(negative), lo, hi)] = -np.inf
    return CapabilityRange(lo, hi, last + g @ centre[:d] - centre[d]), centre


def _project_full(teams: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(g, y_last) of teams already restricted to a capability's support."""
    y = teams.astype(float)
    return y[:, :-1] - y[:, -1:], y[:, -1]

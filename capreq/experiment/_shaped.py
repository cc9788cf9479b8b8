"""Seeded non-cumulative ground truths: diminishing returns and "one is enough" capabilities.

The paper's truths add capabilities: two cameras see twice as much. A shaped truth keeps the
paper's case rule (capreq.experiment._synthetic: relevant types, the pattern of A and b, U(0.2, 1)
values normalised per row, thresholds at a valid share s ~ U(0.25, 0.6)) and changes only how a
type's agents add up. Each (capability, type) entry on the pattern is, independently,

- "one is enough" with probability `one_share` (default 0.25): the first agent adds a_ck, every
  further agent nothing (a radio relay);
- otherwise diminishing returns with a ratio r ~ U(0.2, 0.6): the j-th agent adds a_ck r^(j-1), so
  y agents add g(y) = a_ck (1 - r^y) / (1 - r).

The thresholds are then drawn on these totals (the same quantile rule), so each task keeps its
valid share. The true level weights are `GroundTruth.levels` (C, K, n_s).
"""

from __future__ import annotations

import numpy as np

from capreq.errors import DataError
from capreq.experiment._synthetic import (
    CASES,
    CaseSpec,
    GroundTruth,
    _capabilities,
    _relevant_types,
    _requirement_pattern,
    _thresholds,
)
from capreq.model import level_capability
from capreq.space import TeamSpace

RATIO_RANGE = (0.2, 0.6)  # r of g(y) = a (1 - r^y) / (1 - r)
ONE_SHARE = 0.25  # share of the entries that count their first agent only


def make_shaped_truth(
    case: int | CaseSpec,
    rng: np.random.Generator,
    *,
    one_share: float = ONE_SHARE,
    ratio_range: tuple[float, float] = RATIO_RANGE,
) -> GroundTruth:
    """Draw a ground truth with diminishing returns and "one is enough" capabilities.

    Parameters
    ----------
    case : int or CaseSpec
        A key of `CASES` (its sizes and relevant-type rule), or a spec of one's own.
    rng : numpy.random.Generator
        Every random draw.
    one_share : float, default 0.25
        Probability that an entry counts its first agent only (in [0, 1]).
    ratio_range : (float, float), default (0.2, 0.6)
        The range of the ratio r of the other entries (0 <= low <= high <= 1; r = 1 is cumulative).

    Returns
    -------
    GroundTruth
        With `levels` set; `labels` evaluates them.

    Raises
    ------
    DataError
        When the case is unknown or a parameter is out of range.

    Examples
    --------
    >>> import numpy as np
    >>> truth = make_shaped_truth(0, np.random.default_rng(0))
    >>> truth.levels.shape
    (8, 6, 5)
    >>> bool(np.all(np.diff(truth.levels, axis=2) <= 0))  # each further agent adds no more
    True
    """
    if isinstance(case, int) and case not in CASES:
        raise DataError(f"unknown case {case}; known: {sorted(CASES)}")
    low, high = ratio_range
    if not (0 <= one_share <= 1 and 0 <= low <= high <= 1):
        raise DataError(
            f"need 0 <= one_share <= 1 and 0 <= r_low <= r_high <= 1, got {one_share}, {ratio_range}"
        )
    spec = CASES[case] if isinstance(case, int) else case
    relevant = _relevant_types(spec, rng)
    spaces = [TeamSpace((spec.n_s,) * spec.n_types, tuple(row)) for row in relevant]
    truth_a = _capabilities(spec, rng)
    levels = shaped_levels(truth_a, spec.n_s, rng, one_share=one_share, ratio_range=ratio_range)
    required = _requirement_pattern(spec, truth_a > 0, relevant, rng)
    truth_b = np.zeros((spec.n_capabilities, spec.n_tasks))
    for task, space in enumerate(spaces):
        totals = level_capability(levels, space.enumerate())
        truth_b[:, task] = _thresholds(totals, required[:, task], rng)
    return GroundTruth(spec, truth_a, truth_b, spaces, levels)


def shaped_levels(
    capabilities: np.ndarray,
    n_levels: int,
    rng: np.random.Generator,
    *,
    one_share: float = ONE_SHARE,
    ratio_range: tuple[float, float] = RATIO_RANGE,
) -> np.ndarray:
    """(C, K, n_levels) level weights a_ck r^(j-1), or a_ck then zeros ("one is enough")."""
    capabilities = np.asarray(capabilities, dtype=float)
    ratio = rng.uniform(*ratio_range, size=capabilities.shape)
    ratio[rng.random(capabilities.shape) < one_share] = 0.0
    powers = ratio[:, :, None] ** np.arange(n_levels)[None, None, :]  # 0 ** 0 = 1: the first agent
    return capabilities[:, :, None] * powers

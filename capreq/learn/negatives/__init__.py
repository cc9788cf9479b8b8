"""Learning from the invalid teams too: every valid team accepted, as many invalid ones cut as possible.

`fit_with_negatives` alternates per-capability LPs with soft rows for the negatives, polishes the
rest with a MILP over the disjunction, and places thresholds mid-gap; the dominance helpers
(`minimal_points`, `maximal_points`, `dominates_any`) reduce the rows it needs. See docs/negatives.md.
"""

from __future__ import annotations

from capreq.learn.negatives._dominance import dominates_any, maximal_points, minimal_points
from capreq.learn.negatives._fit import PLACEMENTS, POLISHES, NegativeFit, fit_with_negatives

__all__ = [
    "PLACEMENTS",
    "POLISHES",
    "NegativeFit",
    "dominates_any",
    "fit_with_negatives",
    "maximal_points",
    "minimal_points",
]

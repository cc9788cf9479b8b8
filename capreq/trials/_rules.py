"""The fixed labelling rules: a team's lower estimate of P(success) and the successes out of n it needs.

- ``k_of_n``: valid iff n_success >= ceil(min_probability * n), the paper's "at least 4 of 5";
- ``wilson`` / ``clopper_pearson``: valid iff the one-sided lower confidence bound on the success
  probability, at ``confidence``, is >= min_probability.
"""

from __future__ import annotations

import math

import numpy as np

from capreq.errors import ConfigError

# Float slack for ceil(p * n) and bound comparisons: 0.7 * 10 is 7.000000000000001 in floating point.
EPS = 1e-9


def success_lower_bound(
    n_success: np.ndarray, n_trials: np.ndarray, rule: str, confidence: float
) -> np.ndarray:
    """The rule's lower estimate of P(success): the share for k_of_n, else a one-sided lower bound.

    Parameters
    ----------
    n_success : array-like of int
        Successful trials of each team.
    n_trials : array-like of int
        Trials of each team (0 gives 0).
    rule : {"k_of_n", "wilson", "clopper_pearson"}
        "k_of_n": the success share; "wilson" / "clopper_pearson": that one-sided lower
        confidence bound on the success probability.
    confidence : float
        Confidence level of the bounds (ignored by k_of_n).

    Returns
    -------
    float array
        One estimate in [0, 1] per team.

    Raises
    ------
    ConfigError
        When the rule is unknown.

    Examples
    --------
    >>> import numpy as np
    >>> success_lower_bound(np.array([4, 5]), np.array([5, 5]), "k_of_n", 0.9).tolist()
    [0.8, 1.0]
    >>> success_lower_bound(np.array([4, 5]), np.array([5, 5]), "wilson", 0.9).round(3).tolist()
    [0.514, 0.753]
    """
    k = np.asarray(n_success, dtype=float)
    n = np.asarray(n_trials, dtype=float)
    share = np.divide(k, n, out=np.zeros_like(k), where=n > 0)
    if rule == "k_of_n":
        return share
    if rule == "wilson":
        from scipy.stats import norm

        z = float(norm.ppf(confidence))
        safe_n = np.where(n > 0, n, 1.0)
        centre = share + z * z / (2 * safe_n)
        spread = z * np.sqrt(share * (1 - share) / safe_n + z * z / (4 * safe_n * safe_n))
        bound = (centre - spread) / (1 + z * z / safe_n)
        return np.where(n > 0, np.clip(bound, 0.0, 1.0), 0.0)
    if rule == "clopper_pearson":
        from scipy.stats import beta

        with np.errstate(invalid="ignore"):
            bound = beta.ppf(1 - confidence, k, n - k + 1)
        return np.where((k > 0) & (n > 0), bound, 0.0)
    raise ConfigError(f"labeling.rule: unknown rule {rule!r}; use k_of_n, wilson or clopper_pearson")


def required_successes(n_trials: int, rule: str, min_probability: float, confidence: float) -> int:
    """Fewest successes out of n_trials that make a team valid (n_trials + 1 if none can).

    Parameters
    ----------
    n_trials : int
        Trials per team.
    rule : {"k_of_n", "wilson", "clopper_pearson"}
        The labeling rule.
    min_probability : float
        The success probability a valid team must reach.
    confidence : float
        Confidence level of the bounds (ignored by k_of_n).

    Returns
    -------
    int

    Examples
    --------
    >>> required_successes(5, "k_of_n", 0.8, 0.9)  # the paper's "at least 4 of 5"
    4
    >>> required_successes(5, "wilson", 0.8, 0.9)  # unreachable: 5 trials cannot show P >= 0.8
    6
    """
    if rule == "k_of_n":
        return math.ceil(min_probability * n_trials - EPS)
    k = np.arange(n_trials + 1)
    ok = success_lower_bound(k, np.full_like(k, n_trials), rule, confidence) >= min_probability - EPS
    return int(k[ok][0]) if ok.any() else n_trials + 1

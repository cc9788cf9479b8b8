"""Known answers the mutation run found missing in the rules, the sequential labels and the label stage."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from capreq.trials import success_lower_bound

RULES = ["k_of_n", "wilson", "clopper_pearson"]


@pytest.mark.parametrize("rule", RULES)
def test_a_team_without_trials_has_bound_zero_without_a_warning(rule: str) -> None:
    for size in (2, 8, 64, 256):  # a fresh, not zeroed array would show through at some size
        k = np.tile([0, 3], size // 2)
        n = np.tile([0, 5], size // 2)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no 0 / 0 is ever computed
            bounds = success_lower_bound(k, n, rule, 0.9)
        assert bounds.dtype == float and np.all(bounds[::2] == 0.0)
        assert np.all(bounds[1::2] > 0) and np.all(bounds[1::2] <= 0.6)

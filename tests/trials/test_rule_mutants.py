"""Known answers the mutation run found missing in the rules, the sequential labels and the label stage."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from capreq.config import example_config
from capreq.errors import ConfigError
from capreq.trials import (
    StoppingRule,
    label_trials,
    operating_characteristic,
    required_successes,
    sequential_decision,
    success_lower_bound,
)
from capreq.trials._sequential import team_decisions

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


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"mode": "wald"}, "labeling.sequential: unknown mode 'wald'"),
        ({"max_trials": 0}, r"sim.trials: must be >= 1, got 0"),
        ({"p0": 0.0}, "sprt_p0 < sprt_p1"),
        ({"p1": 1.0}, "sprt_p0 < sprt_p1"),
        ({"p0": 0.7, "p1": 0.7}, "sprt_p0 < sprt_p1"),
        ({"alpha": 0.0}, r"labeling.sprt_alpha: must be in \(0, 0.5\), got 0.0"),
        ({"alpha": 0.5}, "labeling.sprt_alpha"),
        ({"beta": 0.0}, r"labeling.sprt_beta: must be in \(0, 0.5\), got 0.0"),
        ({"beta": 0.5}, "labeling.sprt_beta"),
    ],
)
def test_each_bad_stopping_rule_field_is_named(fields: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        StoppingRule(**{"mode": "sprt", "max_trials": 10, "required": 0, **fields})


def test_the_edges_of_the_valid_stopping_rules() -> None:
    StoppingRule("sprt", 1, 0, p0=0.01, p1=0.99, alpha=0.49, beta=0.01)
    StoppingRule("curtail", 1, 1, p0=0.9, p1=0.1, alpha=0.7)  # sprt's fields matter to sprt only
    StoppingRule("none", 1, 1, alpha=0.0, beta=0.9)


def test_from_config_takes_each_sprt_field_from_its_own_key() -> None:
    config = example_config(
        sim={"trials": 7},
        labeling={"sequential": "sprt", "sprt_p0": 0.3, "sprt_p1": 0.8, "sprt_alpha": 0.05, "sprt_beta": 0.2},
    )
    rule = StoppingRule.from_config(config)
    assert (rule.mode, rule.max_trials, rule.required) == ("sprt", 7, 6)  # ceil(0.8 * 7)
    assert (rule.p0, rule.p1, rule.alpha, rule.beta) == (0.3, 0.8, 0.05, 0.2)
    wilson = example_config(sim={"trials": 7}, labeling={"rule": "wilson", "sequential": "sprt"})
    with pytest.raises(
        ConfigError,
        match=r"labeling.sequential: sprt .* rule 'wilson' .*use sequential: curtail with that rule, "
        r"or rule: k_of_n with sprt$",
    ):
        StoppingRule.from_config(wilson)
    curtail = StoppingRule.from_config(example_config(sim={"trials": 7}, labeling={"rule": "wilson"}))
    assert curtail.required == required_successes(7, "wilson", 0.8, 0.9)


def test_no_trials_decide_nothing_and_label_invalid() -> None:
    for rule in (StoppingRule("none", 3, 2), StoppingRule("curtail", 3, 2), StoppingRule("sprt", 3, 0)):
        assert rule.decide(0, 0) is None and rule.final_label(0, 0) is False
    assert StoppingRule("none", 5, 4).trials_to_decide(0, 0) == 5
    assert StoppingRule("none", 5, 4).trials_to_decide(2, 3) == 2
    assert StoppingRule("none", 5, 4).decide(3, 4) is None and StoppingRule("none", 5, 4).decide(4, 5) is True
    assert StoppingRule("none", 5, 4).decide(3, 5) is False


def test_the_sprt_steps_and_bounds_are_walds() -> None:
    rule = StoppingRule("sprt", 50, 0, p0=0.5, p1=0.8, alpha=0.05, beta=0.2)
    up, down = math.log(0.8 / 0.5), math.log(0.5 / 0.2)
    upper, lower = math.log(0.8 / 0.05), math.log(0.2 / 0.95)
    # the first k successes reaching upper: ceil(upper / up); failures: ceil(-lower / down)
    need_up, need_down = math.ceil(upper / up), math.ceil(-lower / down)
    assert rule.decide(need_up, need_up) is True and rule.decide(need_up - 1, need_up - 1) is None
    assert rule.decide(0, need_down) is False and rule.decide(0, need_down - 1) is None
    assert rule.trials_to_decide(0, 0) == min(need_up, need_down)
    assert rule.trials_to_decide(1, 2) == math.ceil(min((upper - up + down) / up, (up - down - lower) / down))


@pytest.mark.parametrize("p", [[-0.1], [1.1], [[0.5]], [0.2, 2.0]])
def test_operating_characteristic_names_a_bad_probability(p: list) -> None:
    with pytest.raises(ConfigError, match=r"operating_characteristic: p must be a 1-D array in \[0, 1\]"):
        operating_characteristic(StoppingRule("none", 3, 2), p)


def test_operating_characteristic_at_the_certain_ends() -> None:
    oc = operating_characteristic(StoppingRule("curtail", 5, 4), [0.0, 1.0])
    assert oc["accept"].tolist() == [0.0, 1.0] and oc["expected_trials"].tolist() == [2.0, 4.0]
    oc = operating_characteristic(StoppingRule("none", 4, 4), np.array([0.5]))
    assert oc["accept"].tolist() == [1 / 16] and oc["expected_trials"].tolist() == [4.0]


def test_one_trial_bounds_are_the_closed_forms() -> None:
    z2 = 1.2815515655446004**2  # norm.ppf(0.9) squared
    # Wilson with 1 of 1: (1 + z^2/2 - z^2/2) / (1 + z^2); Clopper-Pearson with k of n = k: alpha^(1/n)
    wilson = success_lower_bound(np.array([1, 0]), np.array([1, 1]), "wilson", 0.9)
    assert wilson[0] == pytest.approx(1 / (1 + z2)) and wilson[1] == 0.0
    exact = success_lower_bound(np.array([1, 1, 2]), np.array([1, 5, 2]), "clopper_pearson", 0.9)
    # one success of five: P(X >= 1 | p) = 1 - (1 - p)^5 = 0.1
    assert exact.tolist() == pytest.approx([0.1, 1 - 0.9 ** (1 / 5), 0.1**0.5])


def test_an_unknown_rule_is_named() -> None:
    with pytest.raises(ConfigError, match=r"labeling.rule: unknown rule 'majority'; use k_of_n, wilson"):
        success_lower_bound(np.array([1]), np.array([2]), "majority", 0.9)


def test_a_bound_equal_to_min_probability_within_eps_reaches_it() -> None:
    bound = float(success_lower_bound(np.array([5]), np.array([5]), "clopper_pearson", 0.9)[0])  # 0.1 ** 0.2
    assert required_successes(5, "clopper_pearson", bound, 0.9) == 5
    # the largest min_probability whose slack of 1e-9 still reaches the bound: it is reached too
    p_min = bound + 1e-9
    while p_min - 1e-9 != bound:
        p_min = float(np.nextafter(p_min, 2.0 if p_min - 1e-9 < bound else 0.0))
    assert required_successes(5, "clopper_pearson", p_min, 0.9) == 5
    assert required_successes(5, "clopper_pearson", bound + 2e-9, 0.9) == 6


def test_operating_characteristic_takes_integer_probabilities_and_names_its_columns() -> None:
    oc = operating_characteristic(StoppingRule("curtail", 3, 2), [0, 1])
    assert list(oc.columns) == ["p", "accept", "expected_trials"]
    assert oc["p"].tolist() == [0.0, 1.0] and oc["p"].dtype == float
    assert oc["accept"].tolist() == [0.0, 1.0] and oc["expected_trials"].tolist() == [2.0, 2.0]


SYMMETRIC = {"p0": 0.25, "p1": 0.75, "alpha": 0.1, "beta": 0.1}  # steps log 3, bounds +-2 log 3


def test_trials_to_decide_is_exact_when_the_bound_is_a_whole_number_of_steps() -> None:
    rule = StoppingRule("sprt", 10, 0, **SYMMETRIC)
    assert rule.trials_to_decide(0, 0) == 2  # two successes or two failures decide
    assert rule.trials_to_decide(1, 1) == 1 and rule.trials_to_decide(0, 1) == 1
    assert rule.trials_to_decide(1, 2) == 2


def short_config(sequential: str, trials: int = 4, **labeling: object):
    """example_config with N = trials and the labeling overrides."""
    return example_config(sim={"trials": trials}, labeling={"sequential": sequential, **labeling})


def rows(team: str, outcomes: list[bool]) -> pd.DataFrame:
    """One look-task team's trials: 1 s succeeds (threshold 3.5 s), no time fails."""
    return pd.DataFrame(
        {
            "task": "look",
            "team_id": team,
            "trial": range(len(outcomes)),
            "completion_s": [1.0 if ok else np.nan for ok in outcomes],
        }
    )


def test_a_full_team_before_short_ones_leaves_them_to_the_sequential_rule() -> None:
    # curtail, N = 4, r = ceil(0.8 * 4) = 4: the full team keeps the fixed label, the next ones
    # are undecided (3 of 3 and 2 of 2 still open) and take the share fallback
    trials = pd.concat(
        [rows("1-0", [True] * 4), rows("2-0", [True] * 3), rows("0-1", [True, True])], ignore_index=True
    )
    labels = label_trials(trials, short_config("curtail")).set_index("team_id")
    assert labels.loc["1-0", ["valid", "decided"]].tolist() == [True, True]
    assert labels.loc["2-0", ["valid", "decided"]].tolist() == [True, False]
    assert labels.loc["0-1", ["valid", "decided"]].tolist() == [True, False]


def test_the_sprt_keeps_the_label_of_its_first_crossing_not_of_the_totals() -> None:
    # two successes cross log 9 at trial 2; the eight failures after them (a replayed full run)
    # would say invalid by the totals, but the sweep stopped at trial 2
    outcomes = [True, True] + [False] * 8
    config = short_config("sprt", trials=10, **{f"sprt_{k}": v for k, v in SYMMETRIC.items()})
    row = label_trials(rows("1-0", outcomes), config).iloc[0]
    assert bool(row["valid"]) and bool(row["decided"])
    down = [False, False] + [True] * 8
    row = label_trials(rows("1-0", down), config).iloc[0]
    assert not bool(row["valid"]) and bool(row["decided"])


def test_team_decisions_returns_bool_labels_for_any_fixed_labels() -> None:
    table = pd.DataFrame({"task": "look", "team_id": ["1-0", "2-0"], "trial": 0, "success": [1, 0]})
    valid, decided = team_decisions(table, ["task", "team_id"], StoppingRule("none", 1, 1), [1, 0])
    assert valid.dtype == bool and valid.tolist() == [True, False] and decided.tolist() == [True, True]


def test_the_truncated_sprt_labels_by_the_llr_sign_at_the_cap_ties_valid() -> None:
    for n in (3, 4):
        rule = StoppingRule("sprt", n, 0, **SYMMETRIC)
        # alternating outcomes never lead by 2, so only the cap decides
        assert sequential_decision(rule, np.array([True, False] * 2)[:n]) == (True, n)  # lead 1 or a tie
        assert sequential_decision(rule, np.array([False, True] * 2)[:n]) == (n == 4, n)  # lead -1 or a tie
    assert StoppingRule("sprt", 4, 0, **SYMMETRIC).decide(2, 4) is True  # LLR exactly 0

"""Sequential labels: curtail gives the fixed rule's labels with fewer trials; SPRT; exact OC by DP."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from capreq.config import load_config
from capreq.errors import ConfigError
from capreq.trials import (
    StoppingRule,
    label_trials,
    operating_characteristic,
    replay_sequential,
    required_successes,
    sequential_decision,
)

ROOT = Path(__file__).resolve().parents[2]
# the case study's 365 recorded trials (73 teams x 5), from data/paper_case_study/trials.parquet
RECORDED = Path(__file__).with_name("paper_case_study_trials.csv")


def case_study(**labeling: object):
    """The case-study config with labeling overrides (sequential: curtail unless given)."""
    labeling = {"sequential": "curtail", **labeling}
    config = load_config(ROOT / "configs" / "paper_case_study.yaml")
    return config.model_copy(update={"labeling": config.labeling.model_copy(update=labeling)})


def recorded() -> pd.DataFrame:
    """The recorded trials (failure NaN -> empty)."""
    return pd.read_csv(
        RECORDED, dtype={"failure": str}, keep_default_na=False, na_values={"completion_s": [""]}
    )


def test_curtail_replays_the_case_study_with_identical_labels_and_fewer_trials() -> None:
    trials = recorded()
    fixed = label_trials(trials, case_study(sequential="none"))
    replayed = replay_sequential(trials, case_study(sequential="curtail"))
    curtailed = label_trials(replayed, case_study(sequential="curtail"))
    assert (len(trials), len(replayed)) == (365, 258)
    assert len(fixed) == len(curtailed) == 73
    assert fixed["team_id"].tolist() == curtailed["team_id"].tolist()
    assert fixed["valid"].tolist() == curtailed["valid"].tolist()
    assert curtailed["decided"].all()
    # labelling the full table under curtail is the fixed rule too
    assert label_trials(trials, case_study())["valid"].tolist() == fixed["valid"].tolist()


@pytest.mark.parametrize("rule", ["k_of_n", "wilson", "clopper_pearson"])
@pytest.mark.parametrize("n", [3, 5, 8])
def test_curtail_agrees_with_the_fixed_rule_on_every_sequence(rule: str, n: int) -> None:
    need = required_successes(n, rule, 0.8, 0.9)
    curtail = StoppingRule("curtail", n, need)
    for seq in itertools.product([False, True], repeat=n):
        label, used = sequential_decision(curtail, np.array(seq))
        assert label == (sum(seq) >= need)
        # it stops at the first prefix whose label is certain, whatever the rest would be
        prefix = seq[:used]
        k, f = sum(prefix), used - sum(prefix)
        assert k >= need or f > n - need
        before = seq[: used - 1]
        assert used == 1 or not (sum(before) >= need or len(before) - sum(before) > n - need)


@pytest.mark.parametrize(
    "rule",
    [
        StoppingRule("none", 5, 4),
        StoppingRule("curtail", 5, 4),
        StoppingRule("curtail", 8, 7),
        StoppingRule("sprt", 10, 0, p0=0.6, p1=0.9, alpha=0.1, beta=0.2),
    ],
)
def test_operating_characteristic_matches_enumerating_every_sequence(rule: StoppingRule) -> None:
    probs = np.array([0.0, 0.3, 0.65, 0.8, 0.95, 1.0])
    accept, expected = np.zeros(len(probs)), np.zeros(len(probs))
    for seq in itertools.product([0, 1], repeat=rule.max_trials):
        weight = np.prod([probs if s else 1 - probs for s in seq], axis=0)
        label, used = sequential_decision(rule, np.array(seq, dtype=bool))
        label = rule.final_label(sum(seq), len(seq)) if label is None else label
        accept += weight * label
        expected += weight * used
    oc = operating_characteristic(rule, probs)
    np.testing.assert_allclose(oc["accept"], accept, atol=1e-12)
    np.testing.assert_allclose(oc["expected_trials"], expected, atol=1e-12)


def test_the_issues_facts_about_four_of_five() -> None:
    oc = operating_characteristic(StoppingRule("none", 5, 4), [0.6, 0.7])
    assert oc["accept"].round(2).tolist() == [0.34, 0.53]
    assert oc["expected_trials"].tolist() == [5.0, 5.0]


def test_sprt_is_sharper_than_four_of_five_and_respects_its_error_rates() -> None:
    sprt = StoppingRule("sprt", 40, 0, p0=0.65, p1=0.9, alpha=0.1, beta=0.1)
    oc = operating_characteristic(sprt, [0.65, 0.9])
    # truncation can only move mass to the LLR's sign, so the rates stay near Wald's
    assert oc["accept"].iloc[0] <= 0.12 and oc["accept"].iloc[1] >= 0.88
    fixed = operating_characteristic(StoppingRule("none", 5, 4), [0.65])
    assert oc["accept"].iloc[0] < fixed["accept"].iloc[0] / 3


def test_trials_to_decide_never_overshoots() -> None:
    for rule in (StoppingRule("curtail", 7, 6), StoppingRule("sprt", 15, 0)):
        for n in range(rule.max_trials):
            for k in range(n + 1):
                if rule.decide(k, n) is not None:
                    continue
                step = rule.trials_to_decide(k, n)
                assert 1 <= step <= rule.max_trials - n
                # no mix of outcomes in fewer trials decides
                for j in range(1, step):
                    assert all(rule.decide(k + s, n + j) is None for s in range(j + 1))


def test_sprt_label_stage_and_named_errors() -> None:
    trials = recorded()
    config = case_study(sequential="sprt")
    labels = label_trials(trials, config)
    assert len(labels) == 73 and labels["decided"].dtype == bool
    with pytest.raises(ConfigError, match=r"labeling\.sequential"):
        label_trials(trials, case_study(sequential="sprt", rule="wilson"))
    with pytest.raises(ConfigError, match="sprt_p0"):
        StoppingRule("sprt", 10, 0, p0=0.9, p1=0.8)
    with pytest.raises(ConfigError, match="in \\[0, 1\\]"):
        operating_characteristic(StoppingRule("none", 5, 4), [1.5])


def test_an_undecided_short_team_falls_back_and_says_so() -> None:
    two = pd.DataFrame({"task": "explore", "team_id": "0-0-0-0-4", "trial": [0, 1], "completion_s": 10.0})
    row = label_trials(two, case_study()).iloc[0]  # 2 of 2 succeeded: 4 of 5 still open
    assert row["n_trials"] == 2 and not row["decided"] and row["valid"]
    fixed = label_trials(two, case_study(sequential="none")).iloc[0]
    assert fixed["decided"] and fixed["valid"]

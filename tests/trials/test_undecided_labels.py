"""The label of a team whose trials ended undecided: an imported table or a stopped run with < N trials.

Every team of an imported table (or of a sweep stopped part-way) may have fewer trials than
N = ``sim.trials``. Under ``curtail`` such a team, when its trials settle nothing, is valid iff its
success share reaches the rule's share r / N (r = `required_successes` (N)); under ``sprt`` iff the
log-likelihood ratio is >= 0; under ``none`` the fixed rule labels its n trials. The references below
are written from those statements in exact (integer) arithmetic, and every (successes, trials) state
below N is tried, the states exactly at the rule's share included: a label computed with a stricter
(or looser) share than the rule's fails here.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import pandas as pd
import pytest

from capreq.config import ExperimentConfig, load_config, parse_config
from capreq.trials import import_trials, label_trials, required_successes
from tests.helpers import raw_config

N = 10  # sim.trials; every state below has fewer trials
# rule -> (min_probability, confidence): each makes r = 8 of 10, so 4 of 5 sits exactly on r / N
RULES = {"k_of_n": (0.8, 0.9), "wilson": (0.6, 0.8), "clopper_pearson": (0.6, 0.8)}
# a symmetric SPRT: log(p1 / p0) = log((1 - p0) / (1 - p1)) = log 3 exactly, and the bounds are
# +-log 9 = +-2 log 3: it decides when successes and failures differ by 2, else the LLR's sign
SYMMETRIC_SPRT = {"sprt_p0": 0.25, "sprt_p1": 0.75, "sprt_alpha": 0.1, "sprt_beta": 0.1}
RECORDED = Path(__file__).with_name("paper_case_study_trials.csv")
ROOT = Path(__file__).resolve().parents[2]


def config_for(rule: str, mode: str, **labeling: object) -> ExperimentConfig:
    """Two agent types with room for one team per state, N trials, the rule and sequential mode."""
    p_min, confidence = RULES[rule]
    return parse_config(
        raw_config(
            sampling={"max_per_type": 8, "max_team_size": 16},
            sim={"trials": N, "region_m": 3.0, "log_traces": False, "workers": 1},
            labeling={
                "rule": rule,
                "min_probability": p_min,
                "confidence": confidence,
                "sequential": mode,
                **labeling,
            },
        )
    )


def states() -> list[tuple[int, int]]:
    """Every (successes, trials) with 1 <= trials < N."""
    return [(k, n) for n in range(1, N) for k in range(n + 1)]


def interleaved(k: int, n: int) -> list[bool]:
    """k successes among n trials, alternated while both remain: no prefix strays far from the end."""
    out, s, f = [], k, n - k
    while s or f:
        take = s > 0 and (s >= f)
        out.append(take)
        s, f = (s - 1, f) if take else (s, f - 1)
    return out


def imported(tmp_path: Path, config: ExperimentConfig) -> tuple[pd.DataFrame, dict[str, list[bool]]]:
    """One team per state, written as a rig's CSV and read back with `import_trials`."""
    teams = [(a, b) for a in range(9) for b in range(9) if a + b > 0]
    rows, sequences = ["task,team,trial,completion_s"], {}
    for (k, n), (a, b) in zip(states(), teams, strict=False):
        sequence = interleaved(k, n)
        sequences[f"{a}-{b}"] = sequence
        # explore's threshold is 120 s: 60 s succeeds, an empty time did not finish
        rows += [f"explore,{a}-{b},{t},{'60' if ok else ''}" for t, ok in enumerate(sequence)]
    path = tmp_path / "rig.csv"
    path.write_text("\n".join(rows) + "\n")
    return import_trials(path, config), sequences


def labels_of(trials: pd.DataFrame, config: ExperimentConfig) -> pd.DataFrame:
    """label_trials without the (expected) warning that few trials cannot reach a bound."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return label_trials(trials, config)


def fixed_reference(k: int, n: int, rule: str) -> bool:
    """The fixed rule on n trials: at least required_successes(n) successes."""
    p_min, confidence = RULES[rule]
    return k >= required_successes(n, rule, p_min, confidence)


def curtail_reference(sequence: list[bool], rule: str) -> tuple[bool, bool]:
    """(valid, decided): r successes decide valid, N - r + 1 failures invalid; else share >= r / N."""
    p_min, confidence = RULES[rule]
    r = required_successes(N, rule, p_min, confidence)
    k = f = 0
    for ok in sequence:
        k, f = k + ok, f + (not ok)
        if k >= r:
            return True, True
        if f > N - r:
            return False, True
    return k * N >= r * (k + f), False  # the rule's share r / N, compared without floats


def symmetric_sprt_reference(sequence: list[bool]) -> tuple[bool, bool]:
    """(valid, decided) of the symmetric SPRT: a lead of 2 decides; else the LLR's sign (ties valid)."""
    lead = 0
    for ok in sequence:
        lead += 1 if ok else -1
        if lead >= 2:
            return True, True
        if lead <= -2:
            return False, True
    return lead >= 0, False


@pytest.mark.parametrize("rule", list(RULES))
def test_the_rules_share_is_reached_exactly_by_four_of_five(rule: str) -> None:
    p_min, confidence = RULES[rule]
    assert required_successes(N, rule, p_min, confidence) == 8  # so 4 of 5 is exactly r / N


@pytest.mark.parametrize("rule", list(RULES))
def test_curtail_labels_every_short_team_by_the_rules_share(tmp_path: Path, rule: str) -> None:
    config = config_for(rule, "curtail")
    trials, sequences = imported(tmp_path, config)
    labels = labels_of(trials, config).set_index("team_id")
    assert (labels["n_trials"] < N).all()
    for team, sequence in sequences.items():
        valid, decided = curtail_reference(sequence, rule)
        row = labels.loc[team]
        assert (bool(row["valid"]), bool(row["decided"])) == (valid, decided), (team, sequence)
    # the states on the share decide the bug this file is for: 4 of 5 (and 0 of n) are undecided
    on_share = labels[(labels["n_success"] * N == 8 * labels["n_trials"]) & ~labels["decided"]]
    assert on_share["valid"].all() and len(on_share) >= 1
    just_below = labels[(labels["n_success"] * N < 8 * labels["n_trials"]) & ~labels["decided"]]
    assert not just_below["valid"].any() and len(just_below) >= 10


@pytest.mark.parametrize("rule", list(RULES))
def test_none_labels_every_short_team_by_the_fixed_rule_on_its_trials(tmp_path: Path, rule: str) -> None:
    config = config_for(rule, "none")
    trials, sequences = imported(tmp_path, config)
    labels = labels_of(trials, config).set_index("team_id")
    for team, sequence in sequences.items():
        row = labels.loc[team]
        assert bool(row["valid"]) == fixed_reference(sum(sequence), len(sequence), rule), (team, sequence)
    assert labels["decided"].all()


def test_sprt_labels_every_short_team_by_the_llr_sign(tmp_path: Path) -> None:
    config = config_for("k_of_n", "sprt", **SYMMETRIC_SPRT)
    trials, sequences = imported(tmp_path, config)
    labels = labels_of(trials, config).set_index("team_id")
    for team, sequence in sequences.items():
        valid, decided = symmetric_sprt_reference(sequence)
        row = labels.loc[team]
        assert (bool(row["valid"]), bool(row["decided"])) == (valid, decided), (team, sequence)
    ties = labels[(2 * labels["n_success"] == labels["n_trials"]) & ~labels["decided"]]
    assert ties["valid"].all() and len(ties) == 4  # 1 of 2, 2 of 4, 3 of 6, 4 of 8: the LLR is 0


def test_sprt_with_the_default_rates_labels_short_teams_by_the_llr(tmp_path: Path) -> None:
    config = config_for("k_of_n", "sprt")  # p0 0.65, p1 0.9, alpha = beta = 0.1
    lab = config.labeling
    up, down = math.log(lab.sprt_p1 / lab.sprt_p0), math.log((1 - lab.sprt_p0) / (1 - lab.sprt_p1))
    upper = math.log((1 - lab.sprt_beta) / lab.sprt_alpha)
    lower = math.log(lab.sprt_beta / (1 - lab.sprt_alpha))
    trials, sequences = imported(tmp_path, config)
    labels = labels_of(trials, config).set_index("team_id")
    for team, sequence in sequences.items():
        k = f = 0
        expected = None
        for ok in sequence:
            k, f = k + ok, f + (not ok)
            llr = k * up - f * down
            if llr >= upper or llr <= lower:
                expected = (llr >= upper, True)
                break
        expected = expected or (k * up - f * down >= 0, False)
        row = labels.loc[team]
        assert (bool(row["valid"]), bool(row["decided"])) == expected, (team, sequence)
    assert (~labels["decided"]).sum() >= 10


def recorded() -> pd.DataFrame:
    """The case study's 365 recorded trials (73 teams x 5)."""
    return pd.read_csv(
        RECORDED, dtype={"failure": str}, keep_default_na=False, na_values={"completion_s": [""]}
    )


def case_study(trials: int, **labeling: object) -> ExperimentConfig:
    """The case-study config with N = trials and labeling overrides."""
    config = load_config(ROOT / "configs" / "paper_case_study.yaml")
    return config.model_copy(
        update={
            "labeling": config.labeling.model_copy(update=labeling),
            "sim": config.sim.model_copy(update={"trials": trials}),
        }
    )


@pytest.mark.parametrize("rule", list(RULES))
def test_a_run_capped_at_half_its_trials_labels_by_the_rules_share(rule: str) -> None:
    # the recorded 5 trials per team, against a config that asks for 10: a sweep stopped half-way
    p_min, confidence = RULES[rule]
    config = case_study(N, rule=rule, min_probability=p_min, confidence=confidence, sequential="curtail")
    trials = recorded()
    labels = labels_of(trials, config)
    thresholds = {task.name: task.threshold_s for task in config.tasks}
    success = trials["completion_s"].le(trials["task"].map(thresholds)).to_numpy()
    for (task, team), rows in trials.groupby(["task", "team_id"], sort=False).indices.items():
        ordered = rows[trials["trial"].to_numpy()[rows].argsort(kind="stable")]
        valid, decided = curtail_reference(list(success[ordered]), rule)
        row = labels[(labels["task"] == task) & (labels["team_id"] == team)].iloc[0]
        assert (bool(row["valid"]), bool(row["decided"])) == (valid, decided), (task, team)
    # 5 trials settle 8 of 10 only by 3 failures; 4 of 5 is undecided and exactly on the share
    four = labels[labels["n_success"] == 4]
    assert len(four) >= 1 and four["valid"].all() and not four["decided"].any()

"""Property tests of the labelling rules: each mathematical statement of the rules, on random instances.

- curtail gives the fixed rule's label for every trial sequence, and stops at the first prefix that
  settles it;
- the SPRT's decision is where its log-likelihood ratio first leaves (log B, log A), else the sign;
- `trials_to_decide` never runs a trial the rule would have skipped, and is the fewest that can decide;
- the labels are monotone in the successes (a success more never turns a valid team invalid).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from capreq.trials import StoppingRule, required_successes, sequential_decision, success_lower_bound

FAST = settings(max_examples=150, deadline=None)
RULES = st.sampled_from(["k_of_n", "wilson", "clopper_pearson"])
P_MIN = st.integers(5, 100).map(lambda i: i / 100)  # as configs write them
CONFIDENCE = st.floats(0.5, 0.99)


@st.composite
def sprt_rules(draw: st.DrawFn) -> StoppingRule:
    """A valid SPRT: 0 < p0 < p1 < 1, alpha and beta in (0, 0.5), N up to 30."""
    p0 = draw(st.floats(0.02, 0.9))
    p1 = draw(st.floats(p0 + 0.05, 0.98)) if p0 + 0.05 < 0.98 else 0.98
    alpha, beta = draw(st.floats(0.01, 0.45)), draw(st.floats(0.01, 0.45))
    return StoppingRule("sprt", draw(st.integers(1, 30)), 0, p0=p0, p1=p1, alpha=alpha, beta=beta)


@st.composite
def count_rules(draw: st.DrawFn) -> StoppingRule:
    """none or curtail with the r of a random fixed rule at a random N."""
    n = draw(st.integers(1, 20))
    r = required_successes(n, draw(RULES), draw(P_MIN), draw(CONFIDENCE))
    return StoppingRule(draw(st.sampled_from(["none", "curtail"])), n, r)


ANY_RULE = st.one_of(sprt_rules(), count_rules())


def outcomes(rule: StoppingRule, successes: list[bool]) -> tuple[bool, int]:
    """The label a whole sequence ends with (decided or fallback) and the trials it used."""
    label, used = sequential_decision(rule, np.array(successes, dtype=bool))
    return (rule.final_label(sum(successes), len(successes)) if label is None else label), used


@FAST
@given(rule=RULES, p_min=P_MIN, confidence=CONFIDENCE, data=st.data())
def test_curtail_gives_the_fixed_rules_label_for_every_sequence(
    rule: str, p_min: float, confidence: float, data: st.DataObject
) -> None:
    n = data.draw(st.integers(1, 25))
    sequence = data.draw(st.lists(st.booleans(), min_size=n, max_size=n))
    r = required_successes(n, rule, p_min, confidence)
    fixed = bool(
        success_lower_bound(np.array([sum(sequence)]), np.array([n]), rule, confidence)[0] >= p_min - 1e-9
    )
    label, used = sequential_decision(StoppingRule("curtail", n, r), np.array(sequence, dtype=bool))
    assert label is fixed
    # it stops at the first prefix whose label no continuation can change
    k, f = sum(sequence[:used]), used - sum(sequence[:used])
    assert k >= r or f > n - r
    before_k, before_f = sum(sequence[: used - 1]), used - 1 - sum(sequence[: used - 1])
    assert used == 1 or not (before_k >= r or before_f > n - r)  # every team gets one trial


@FAST
@given(rule=sprt_rules(), data=st.data())
def test_the_sprt_decides_where_its_llr_first_leaves_the_bounds(
    rule: StoppingRule, data: st.DataObject
) -> None:
    sequence = data.draw(st.lists(st.booleans(), min_size=1, max_size=rule.max_trials))
    up, down = math.log(rule.p1 / rule.p0), math.log((1 - rule.p0) / (1 - rule.p1))
    upper, lower = math.log((1 - rule.beta) / rule.alpha), math.log(rule.beta / (1 - rule.alpha))
    label, used = sequential_decision(rule, np.array(sequence, dtype=bool))
    llrs = np.cumsum([up if ok else -down for ok in sequence])
    crossed = np.flatnonzero((llrs >= upper - 1e-9) | (llrs <= lower + 1e-9))
    clear = np.flatnonzero((llrs >= upper + 1e-9) | (llrs <= lower - 1e-9))
    if len(crossed) and len(clear) and crossed[0] == clear[0]:  # not within rounding of a bound
        assert used == crossed[0] + 1 and label is bool(llrs[crossed[0]] >= upper)
    elif not len(crossed):
        assert used == len(sequence)
        if len(sequence) == rule.max_trials:
            assert label is bool(llrs[-1] >= 0)  # truncated at N: the LLR's sign
        else:
            assert label is None and rule.final_label(sum(sequence), len(sequence)) is bool(llrs[-1] >= 0)


@FAST
@given(rule=ANY_RULE, data=st.data())
def test_trials_to_decide_never_runs_a_trial_the_rule_would_skip(
    rule: StoppingRule, data: st.DataObject
) -> None:
    n = data.draw(st.integers(0, rule.max_trials))
    k = data.draw(st.integers(0, n))
    if rule.mode == "curtail" and rule.required > rule.max_trials and n == 0:
        return  # the unreachable rule's first trial: test_an_unreachable_rule_still_runs_one_trial
    step = rule.trials_to_decide(k, n)
    if rule.decide(k, n) is not None or n >= rule.max_trials:
        assert step == 0
        return
    assert 1 <= step <= rule.max_trials - n
    if rule.mode == "none":
        assert step == rule.max_trials - n
    # no mix of outcomes in fewer trials decides: the batch wastes nothing
    for j in range(1, step):
        assert all(rule.decide(k + s, n + j) is None for s in range(j + 1)), (k, n, j)
    # and it is the fewest: after `step` trials some outcome decides (or the cap is reached)
    reached = n + step >= rule.max_trials
    assert reached or any(rule.decide(k + s, n + step) is not None for s in range(step + 1))


@FAST
@given(rule=ANY_RULE, data=st.data())
def test_a_success_more_never_turns_a_valid_team_invalid(rule: StoppingRule, data: st.DataObject) -> None:
    sequence = data.draw(st.lists(st.booleans(), min_size=1, max_size=rule.max_trials))
    failures = [i for i, ok in enumerate(sequence) if not ok]
    if not failures:
        return
    better = list(sequence)
    better[data.draw(st.sampled_from(failures))] = True
    assert outcomes(rule, better)[0] >= outcomes(rule, sequence)[0]
    n = len(sequence)
    assert all(rule.final_label(k, n) <= rule.final_label(k + 1, n) for k in range(n))


@FAST
@given(rule=RULES, p_min=P_MIN, confidence=CONFIDENCE, n=st.integers(1, 40))
def test_lower_bounds_and_fixed_labels_are_monotone_in_successes(
    rule: str, p_min: float, confidence: float, n: int
) -> None:
    k = np.arange(n + 1)
    bounds = success_lower_bound(k, np.full_like(k, n), rule, confidence)
    assert np.all(np.diff(bounds) >= -1e-12) and np.all((bounds >= 0) & (bounds <= k / n + 1e-12))
    valid = bounds >= p_min - 1e-9
    r = required_successes(n, rule, p_min, confidence)
    assert valid.tolist() == (k >= r).tolist()  # "at least r of n", r = n + 1 when unreachable


def test_an_unreachable_rule_still_runs_one_trial() -> None:
    r = required_successes(5, "wilson", 0.8, 0.9)
    assert r == 6  # 5 trials cannot show P >= 0.8 at 90 %: every team is invalid, after one trial
    rule = StoppingRule("curtail", 5, r)
    assert rule.decide(0, 0) is None and rule.decide(0, 1) is False and rule.decide(1, 1) is False
    assert rule.trials_to_decide(0, 0) == 1

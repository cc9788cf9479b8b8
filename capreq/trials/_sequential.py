"""Sequential labels: decide a team as soon as its trials settle the label, and each rule's exact OC.

A team gets at most N = ``sim.trials`` trials, one after another. ``labeling.sequential`` says when
it may stop early:

- ``none``: never; the fixed rule labels all N trials.
- ``curtail``: as soon as the fixed rule's label at N is certain: r = `required_successes` (N)
  successes seen (valid), or N - r + 1 failures seen (invalid). The labels are exactly the fixed
  rule's (for k_of_n, wilson and clopper_pearson alike: each is "at least r of N"), with fewer trials.
- ``sprt``: Wald's sequential probability ratio test of p0 against p1 (alpha, beta), truncated at
  N trials, where the log-likelihood ratio's sign decides.

`operating_characteristic` computes, by dynamic programming over the trial sequence (not by
simulation), each rule's acceptance probability and expected number of trials against the true
success probability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.errors import ConfigError
from capreq.trials._rules import required_successes

SEQUENTIAL_MODES = ("none", "curtail", "sprt")


@dataclass(frozen=True)
class StoppingRule:
    """When a team's trials decide its label, and which label.

    Parameters
    ----------
    mode : {"none", "curtail", "sprt"}
        See the module docstring.
    max_trials : int
        N, the most trials of one team (``sim.trials``).
    required : int
        Successes out of N that make a team valid under the fixed rule (none and curtail).
    p0, p1 : float
        sprt: the success probabilities of an invalid and of a valid team (0 < p0 < p1 < 1).
    alpha, beta : float
        sprt: the error rates, P(valid | p0) and P(invalid | p1), in (0, 0.5).

    Examples
    --------
    >>> rule = StoppingRule("curtail", 5, 4)
    >>> rule.decide(4, 4), rule.decide(1, 3), rule.decide(3, 4)
    (True, False, None)
    >>> rule.trials_to_decide(3, 4)  # one more trial settles it either way
    1
    """

    mode: str
    max_trials: int
    required: int
    p0: float = 0.65
    p1: float = 0.9
    alpha: float = 0.1
    beta: float = 0.1

    def __post_init__(self) -> None:
        """Check the fields against each other (named ConfigErrors)."""
        if self.mode not in SEQUENTIAL_MODES:
            raise ConfigError(f"labeling.sequential: unknown mode {self.mode!r}; use {SEQUENTIAL_MODES}")
        if self.max_trials < 1:
            raise ConfigError(f"sim.trials: must be >= 1, got {self.max_trials}")
        if self.mode == "sprt":
            if not 0 < self.p0 < self.p1 < 1:
                raise ConfigError(f"labeling.sprt_p0 < sprt_p1 must hold in (0, 1), got {self.p0}, {self.p1}")
            for name, value in (("sprt_alpha", self.alpha), ("sprt_beta", self.beta)):
                if not 0 < value < 0.5:
                    raise ConfigError(f"labeling.{name}: must be in (0, 0.5), got {value}")

    @classmethod
    def from_config(cls, config: ExperimentConfig) -> StoppingRule:
        """The stopping rule of a config's ``labeling`` section with N = ``sim.trials``.

        Raises
        ------
        ConfigError
            When ``sequential: sprt`` is combined with a confidence-bound rule: stopping as soon as
            a Wilson or Clopper-Pearson bound crosses is repeated testing, whose error exceeds the
            stated confidence (curtail is the sound sequential form of those rules).
        """
        lab = config.labeling
        mode = lab.sequential
        if mode == "sprt" and lab.rule != "k_of_n":
            raise ConfigError(
                f"labeling.sequential: sprt is its own test and cannot be combined with rule "
                f"{lab.rule!r} (stopping when a confidence bound first crosses inflates its error); "
                "use sequential: curtail with that rule, or rule: k_of_n with sprt"
            )
        n = config.sim.trials
        return cls(
            mode,
            n,
            required_successes(n, lab.rule, lab.min_probability, lab.confidence),
            lab.sprt_p0,
            lab.sprt_p1,
            lab.sprt_alpha,
            lab.sprt_beta,
        )

    # ---- the SPRT's log-likelihood ratio --------------------------------------------------------
    def _steps(self) -> tuple[float, float, float, float]:
        """(up per success, down per failure, upper bound, lower bound) of the SPRT's LLR."""
        up = math.log(self.p1 / self.p0)
        down = math.log((1 - self.p0) / (1 - self.p1))
        return up, down, math.log((1 - self.beta) / self.alpha), math.log(self.beta / (1 - self.alpha))

    def _llr(self, k: int, f: int) -> float:
        """The log-likelihood ratio of p1 against p0 after k successes and f failures."""
        up, down, _, _ = self._steps()
        return k * up - f * down

    # ---- decisions ------------------------------------------------------------------------------
    def decide(self, n_success: int, n_trials: int) -> bool | None:
        """The label once the trials settle it (True valid, False invalid), else None.

        Parameters
        ----------
        n_success, n_trials : int
            The team's successes and trials so far (in trial order, the first n_trials).

        Returns
        -------
        bool or None
        """
        k, n = int(n_success), int(n_trials)
        if n == 0:
            return None  # every team gets at least one trial, so it has a row in the trials table
        f = n - k
        cap = self.max_trials
        if self.mode == "sprt":
            llr = self._llr(k, f)
            _, _, upper, lower = self._steps()
            if llr >= upper - 1e-12:
                return True
            if llr <= lower + 1e-12:
                return False
            return bool(llr >= 0) if n >= cap else None
        if self.mode == "curtail" or n >= cap:
            if k >= self.required:
                return True
            if f > cap - self.required:
                return False
        return None

    def final_label(self, n_success: int, n_trials: int) -> bool:
        """The label of a team whose trials ended (decided or not): `decide`, else its fallback.

        An undecided team (fewer trials than the rule needs, e.g. an imported table) is valid when
        its success share reaches required / N (sprt: when the log-likelihood ratio is >= 0).
        """
        decided = self.decide(n_success, n_trials)
        if decided is not None:
            return decided
        if n_trials == 0:
            return False
        if self.mode == "sprt":
            return bool(self._llr(n_success, n_trials - n_success) >= 0)
        return n_success / n_trials >= self.required / self.max_trials - 1e-9

    def trials_to_decide(self, n_success: int, n_trials: int) -> int:
        """Fewest further trials after which a decision is possible (0: decided or at the cap).

        Running exactly this many trials at once never runs a trial the sequential rule would have
        skipped: no decision can come earlier than after the last of them.
        """
        k, n = int(n_success), int(n_trials)
        if self.decide(k, n) is not None or n >= self.max_trials:
            return 0
        left = self.max_trials - n
        if self.mode == "none":
            return left
        if self.mode == "curtail":
            # undecided below the cap: one trial at least, also when N trials can never reach r
            return max(1, min(self.required - k, self.max_trials - self.required + 1 - (n - k), left))
        up, down, upper, lower = self._steps()
        llr = self._llr(k, n - k)
        to_upper = math.ceil((upper - llr) / up - 1e-12)
        to_lower = math.ceil((llr - lower) / down - 1e-12)
        return max(1, min(to_upper, to_lower, left))


def operating_characteristic(rule: StoppingRule, p: np.ndarray | list[float]) -> pd.DataFrame:
    """Exact acceptance probability and expected trials of a stopping rule against P(success).

    Dynamic programming over the states (successes, failures) of the trial sequence: each
    undecided state passes its probability on to (k + 1, f) with p and to (k, f + 1) with 1 - p;
    a decided state absorbs it. Nothing is simulated.

    Parameters
    ----------
    rule : StoppingRule
        The rule (mode, N, and its parameters).
    p : array-like of float
        True success probabilities in [0, 1].

    Returns
    -------
    DataFrame
        Columns p, accept (P(labelled valid)) and expected_trials (E[trials run]).

    Examples
    --------
    >>> oc = operating_characteristic(StoppingRule("curtail", 5, 4), [0.6, 0.7, 0.9])
    >>> oc.round(3).to_dict("list")  # doctest: +NORMALIZE_WHITESPACE
    {'p': [0.6, 0.7, 0.9], 'accept': [0.337, 0.528, 0.919], 'expected_trials': [3.834, 4.106, 4.254]}
    """
    probs = np.asarray(p, dtype=float)
    if np.any((probs < 0) | (probs > 1)) or probs.ndim != 1:
        raise ConfigError(f"operating_characteristic: p must be a 1-D array in [0, 1], got {p!r}")
    cap = rule.max_trials
    accept = np.zeros_like(probs)
    expected = np.zeros_like(probs)
    # mass[k] = P(k successes after n trials, still undecided) for the current n
    mass = np.zeros((cap + 1, len(probs)))
    mass[0] = 1.0
    for n in range(cap + 1):
        for k in range(n + 1):
            if not mass[k].any():
                continue
            label = rule.decide(k, n) if n < cap else rule.final_label(k, n)
            if label is not None:
                accept += mass[k] * label
                expected += mass[k] * n
                mass[k] = 0.0
        if n == cap:
            break
        moved = np.zeros_like(mass)
        moved[1:] += mass[:-1] * probs
        moved += mass * (1 - probs)
        mass = moved
    return pd.DataFrame({"p": probs, "accept": accept, "expected_trials": expected})


def sequential_decision(rule: StoppingRule, successes: np.ndarray) -> tuple[bool | None, int]:
    """The label a team's trials (in trial order) settle under a rule, and how many trials it took.

    Parameters
    ----------
    rule : StoppingRule
        The stopping rule.
    successes : (n,) bool array
        Whether each trial succeeded, in trial order.

    Returns
    -------
    (bool or None, int)
        The decided label (None: not decided by these trials) and the trials it used (all of them
        when undecided).

    Examples
    --------
    >>> import numpy as np
    >>> sequential_decision(StoppingRule("curtail", 5, 4), np.array([1, 0, 0, 1, 1], dtype=bool))
    (False, 3)
    >>> sequential_decision(StoppingRule("curtail", 5, 4), np.array([1, 1, 0], dtype=bool))
    (None, 3)
    """
    k = 0
    for n, success in enumerate(np.asarray(successes, dtype=bool), start=1):
        k += int(success)
        label = rule.decide(k, n)
        if label is not None:
            return label, n
    return None, len(successes)


def team_decisions(
    table: pd.DataFrame, keys: list[str], rule: StoppingRule, fixed_valid: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(valid, decided) per group of ``table.groupby(keys, sort=False)``, under a sequential rule.

    `fixed_valid` is the fixed rule's label of each group on all its trials: ``none`` keeps it, and so
    does ``curtail`` for a team with at least N trials (the curtailed label equals it there). Otherwise
    the trials in order decide; an undecided team gets `StoppingRule.final_label` and decided False.
    """
    valid = np.asarray(fixed_valid, dtype=bool).copy()
    decided = np.ones(len(valid), dtype=bool)
    if rule.mode == "none":
        return valid, decided
    codes = table.groupby(keys, sort=False).ngroup().to_numpy()  # numbered as the aggregation's rows
    order = np.argsort(codes, kind="stable")
    trial_numbers, success = table["trial"].to_numpy(), table["success"].to_numpy(dtype=bool)
    for index, rows in enumerate(np.split(order, np.flatnonzero(np.diff(codes[order])) + 1)):
        if rule.mode == "curtail" and len(rows) >= rule.max_trials:
            continue
        ordered = success[rows[np.argsort(trial_numbers[rows], kind="stable")]]
        label, _ = sequential_decision(rule, ordered)
        decided[index] = label is not None
        valid[index] = label if label is not None else rule.final_label(int(ordered.sum()), len(ordered))
    return valid, decided

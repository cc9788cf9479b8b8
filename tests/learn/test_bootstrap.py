"""The two-level bootstrap: known answers on tiny data, determinism across executors, named errors."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd
import pytest

from capreq.config import example_config
from capreq.errors import DataError, NotFittedError
from capreq.learn import ModelBootstrap, agents_alone, bootstrap_from_labels, bootstrap_samples

ONE = (np.ones((1, 2), bool), np.ones((1, 1), bool))  # one capability both types may hold, one task


def _fit(counts: list[int] | None, seed: int = 0, **kw) -> ModelBootstrap:
    teams = np.array([[1, 0], [2, 0], [0, 1], [0, 2]])
    valid = np.array([False, True, False, True])
    extra = {}
    if counts is not None:
        extra = {"n_trials": [5] * 4, "n_success": counts, "required": [4] * 4}
    boot = ModelBootstrap(*ONE, n_boot=kw.pop("n_boot", 40), random_state=seed, **kw)
    return boot.fit(teams, np.zeros(4, int), valid, **extra)


def test_sure_labels_and_a_team_above_every_positive_is_accepted_unless_positives_are_lost() -> None:
    boot = _fit([0, 5, 0, 5], n_boot=30)  # 0/5 and 5/5: relabelling never changes a label
    pi = boot.acceptance(np.array([[2, 2], [0, 0]]), np.array([0, 0]))
    # only a replicate that drew neither valid team (probability 1/16) rejects (2, 2)
    assert pi.tolist() == [1.0 - boot.degenerate_[:, 0].mean(), 0.0]


def test_trial_resampling_makes_a_borderline_label_uncertain() -> None:
    sure = _fit([0, 5, 0, 5], n_boot=30)
    borderline = _fit([0, 5, 0, 4], n_boot=30)  # (0, 2) at 4/5: valid in ~74 % of relabels
    team = (np.array([[0, 2]]), np.array([0]))
    assert borderline.acceptance(*team)[0] < sure.acceptance(*team)[0]


def test_a_replicate_without_a_valid_team_accepts_nothing_for_that_task() -> None:
    boot = _fit([0, 4, 0, 0], n_boot=30)  # one borderline positive; relabels or resampling lose it
    assert boot.degenerate_[:, 0].any()
    lost = boot.degenerate_[:, 0]
    assert np.isinf(boot.requirements_[lost, 0, 0]).all()
    assert boot.acceptance(np.array([[4, 4]]), np.array([0]))[0] == pytest.approx(1 - lost.mean())


def test_same_seed_same_refits_whatever_runs_them() -> None:
    serial = _fit([0, 5, 1, 4], seed=3, n_boot=12)
    with ThreadPoolExecutor(2) as pool:
        pooled = _fit([0, 5, 1, 4], seed=3, n_boot=12, executor=pool, workers=3)
    np.testing.assert_array_equal(serial.capabilities_, pooled.capabilities_)
    np.testing.assert_array_equal(serial.requirements_, pooled.requirements_)
    assert not np.array_equal(serial.requirements_, _fit([0, 5, 1, 4], seed=4, n_boot=12).requirements_)


def test_agents_alone_is_b_over_a_and_inf_for_a_type_without_the_capability() -> None:
    a = np.array([[[0.5, 0.0]]])  # one refit, one capability, two types
    b = np.array([[[2.0, 0.0]]])  # two tasks: the second requires none
    ratio = agents_alone(a, b)
    assert ratio.shape == (1, 1, 2, 2)
    assert ratio[0, 0, 0].tolist() == [4.0, np.inf]
    assert ratio[0, 0, 1].tolist() == [0.0, 0.0]


def test_bad_input_is_named() -> None:
    with pytest.raises(DataError, match="n_boot"):
        ModelBootstrap(*ONE, n_boot=0).fit(np.array([[1, 0]]), np.array([0]), np.array([True]))
    with pytest.raises(DataError, match="all three or none"):
        ModelBootstrap(*ONE).fit(np.array([[1, 0]]), np.array([0]), np.array([True]), n_trials=[5])
    with pytest.raises(NotFittedError):
        ModelBootstrap(*ONE).acceptance(np.array([[1, 0]]), np.array([0]))


def _labels() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "task": ["look", "look", "fetch", "fetch"],
            "scout": [1, 2, 0, 0],
            "lifter": [0, 0, 1, 2],
            "valid": [False, True, False, True],
            "n_trials": [5] * 4,
            "n_success": [1, 5, 2, 5],
            "required_successes": [4] * 4,
        }
    )


def test_the_stage_writes_samples_that_read_back_and_tables_per_team() -> None:
    config = example_config(learning={"capabilities": ["P"], "capability_mask": {}, "requirement_mask": {}})
    assert bootstrap_from_labels(_labels(), config)["n_boot"] == 0
    with pytest.raises(DataError, match=r"learning\.bootstrap"):
        bootstrap_samples({"n_boot": 0})
    config = config.model_copy(update={"learning": config.learning.model_copy(update={"bootstrap": 15})})
    report = bootstrap_from_labels(_labels(), config)
    assert report == bootstrap_from_labels(_labels(), config)  # same config and seed, same artifact
    a, b, tol = bootstrap_samples(report)
    assert a.shape == (15, 1, 2) and b.shape == (15, 1, 2) and tol > 0
    assert [row["team_id"] for row in report["acceptance"]] == ["1-0", "2-0", "0-1", "0-2"]
    assert {row["agent_type"] for row in report["agents_alone"]} == {"scout", "lifter"}


def test_the_report_logs_into_a_model_view_tab(tmp_path) -> None:
    import rerun.blueprint as rrb

    from capreq.viz import bootstrap_tab, log_bootstrap, save_recording

    config = example_config(
        learning={"capabilities": ["P"], "capability_mask": {}, "requirement_mask": {}, "bootstrap": 8}
    )
    report = bootstrap_from_labels(_labels(), config)
    assert [row["valid"] for row in report["acceptance"]] == [False, True, False, True]

    def build(rec):
        log_bootstrap(rec, report)
        return rrb.Blueprint(rrb.Tabs(bootstrap_tab(report)))

    assert save_recording(tmp_path / "model.rrd", build).stat().st_size > 0
    with pytest.raises(DataError, match="no refits"):
        bootstrap_tab({"n_boot": 0})

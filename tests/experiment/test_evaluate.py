"""The computational evaluation on a tiny case: table columns and values, figure, CLI."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import EVALUATION_CASES, EVALUATION_METHODS, EVALUATION_MODES, EvaluationConfig
from capreq.errors import DataError
from capreq.experiment._evaluate import COLUMNS, METHODS, MODES, case_data, evaluate, run_evaluation
from capreq.experiment._synthetic import CASES, CaseSpec, make_ground_truth
from capreq.learn._learner import CapabilityLearner


@pytest.fixture(scope="module")
def table() -> pd.DataFrame:
    """Case 0, two seeds, both modes, with and without a 10 % pattern error."""
    return evaluate(cases=[0], seeds=[0, 1], pattern_errors=[0.0, 0.1])


def test_columns_and_one_row_per_combination(table: pd.DataFrame) -> None:
    assert list(table.columns) == COLUMNS
    assert len(table) == 2 * 2 * 2
    assert set(table["mode"]) == {"entire", "random"} and set(table["method"]) == {"paper"}
    entire = table[table["mode"] == "entire"]
    random = table[table["mode"] == "random"]
    assert (entire["n_train"] == entire["n_test"]).all() and (entire["n_test"] == 8 * 1295).all()
    assert (random["n_train"] == 8 * 200).all()
    assert table["error"].between(0, 1).all()
    np.testing.assert_allclose(table["error"], table["false_positive"] + table["false_negative"])


def test_paper_method_never_rejects_a_training_positive(table: pd.DataFrame) -> None:
    # With the true pattern, the entire-space fit accepts every valid team: only false positives.
    exact = table[(table["mode"] == "entire") & (table["pattern_error"] == 0)]
    assert (exact["false_negative"] == 0).all()
    assert (exact["status"] == "optimal:8").all()


def test_error_matches_a_direct_fit(table: pd.DataFrame) -> None:
    truth, trains = case_data(0, 1)
    teams, tasks, valid = trains["entire"]
    learner = CapabilityLearner(truth.capability_mask, truth.requirement_mask).fit(*trains["random"])
    direct = float(np.mean(learner.predict(teams, tasks) != valid))
    row = table[(table["seed"] == 1) & (table["mode"] == "random") & (table["pattern_error"] == 0)]
    assert row["error"].item() == pytest.approx(direct)
    assert row["negatives_accepted"].item() == learner.negatives_accepted_


def test_same_arguments_same_table(table: pd.DataFrame) -> None:
    again = evaluate(cases=[0], seeds=[0, 1], pattern_errors=[0.0, 0.1])
    cols = [c for c in COLUMNS if c != "fit_s"]
    pd.testing.assert_frame_equal(table[cols], again[cols])


def test_unknown_choices_are_named() -> None:
    with pytest.raises(DataError, match="unknown mode"):
        evaluate(cases=[0], modes=["all"])
    with pytest.raises(DataError, match="unknown method"):
        evaluate(cases=[0], methods=["svm"])


def test_the_evaluation_parameters_know_the_evaluations_choices() -> None:
    """EvaluationConfig (capreq.config, below the experiment layer) names what evaluate() runs."""
    assert tuple(CASES) == EVALUATION_CASES
    assert tuple(MODES) == EVALUATION_MODES
    assert tuple(METHODS) == EVALUATION_METHODS
    config = EvaluationConfig(cases=[0], modes=["random"], seeds=[0], per_task=20)
    assert evaluate(cases=config.cases, **config.options())["mode"].unique().tolist() == ["random"]


def test_run_evaluation_writes_table_figure_and_markdown(tmp_path) -> None:
    df, paths = run_evaluation(tmp_path, cases=[0], seeds=[0], modes=["random"])
    assert pd.read_parquet(paths["table"]).shape == df.shape
    assert paths["figure"].read_bytes()[:4] == b"\x89PNG"
    text = paths["timing"].read_text()
    assert "| 0 | 8 | 6 | 8 | 5 | 1.5k | 1.3k |" in text and "random paper fit s" in text


def test_cli_evaluate_prints_the_tables(tmp_path) -> None:
    result = CliRunner().invoke(
        app, ["evaluate", "--cases", "0", "--seeds", "1", "--modes", "random", "--out", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    assert "Prediction error" in result.output and (tmp_path / "evaluation.parquet").exists()
    bad = CliRunner().invoke(app, ["evaluate", "--cases", "0", "--methods", "svm", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "unknown method" in bad.output


def test_custom_case_spec_is_accepted() -> None:

    spec = CaseSpec(99, 2, 3, 2, 2, ((2, 2),), 8, 0, 0)
    truth = make_ground_truth(spec, np.random.default_rng(0))
    assert truth.space_sizes().tolist() == [8, 8]

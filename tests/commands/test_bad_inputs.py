"""Bad inputs of the CLI and the library get named errors (docs/errors.md), never a traceback."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from capreq import CapabilityLearner
from capreq.allocate import solve_allocation
from capreq.cli import app
from capreq.errors import DataError
from tests.allocate.helpers import line_problem
from tests.helpers import REPO

TEMPLATE = str(REPO / "configs" / "rig_template.yaml")


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--solver", "gurobi"], "unknown solver 'gurobi'"),
        (["--formulation", "foo"], "unknown formulation 'foo'"),
        (["--time-limit", "0"], "must be > 0 seconds, got 0"),
        (["--time-limit", "-5"], "must be > 0 seconds, got -5"),
    ],
)
def test_allocate_options_are_refused_with_rc_2(options: list[str], message: str) -> None:
    result = CliRunner().invoke(app, ["allocate", TEMPLATE, *options])
    assert result.exit_code == 2, result.output
    assert message in " ".join(result.output.split())  # the usage box wraps long lines
    assert not isinstance(result.exception, ValueError)


def test_solve_allocation_refuses_negative_requirements() -> None:
    with pytest.raises(DataError, match=r"requirements must be non-negative; requirements\[0, 1\] = -1.0"):
        solve_allocation(line_problem([3.0, 6.0], [1.0, -1.0], [2], [1.0], [1.0]))


def test_the_learner_refuses_fractional_agent_counts() -> None:
    learner = CapabilityLearner(np.ones((1, 2), bool), np.ones((1, 1), bool))
    with pytest.raises(DataError, match=r"non-integer agent counts .*row 1 is \[1.5, 0.0\]"):
        learner.fit(np.array([[1, 0], [1.5, 0]]), np.array([0, 0]), np.array([True, False]))


def test_report_mode_with_negatives_records_inf_like_the_plain_learner() -> None:
    # task 1 requires the capability but none of its teams is valid: b[0, 1] is unbounded
    teams = np.array([[1, 0], [0, 1], [1, 1]])
    tasks, valid = np.array([0, 0, 1]), np.array([True, True, False])
    masks = (np.ones((1, 2), bool), np.ones((1, 2), bool))
    plain = CapabilityLearner(*masks, on_degenerate="report").fit(teams, tasks, valid)
    negatives = CapabilityLearner(*masks, on_degenerate="report", use_negatives=True).fit(teams, tasks, valid)
    assert negatives.status_ == plain.status_ == ["unbounded"]
    assert np.isinf(negatives.requirements_[0, 1]) and np.isinf(negatives.objective_[0])
    assert not negatives.predict(np.array([[5, 5]]), np.array([1]))[0]
    assert negatives.predict(teams[valid], tasks[valid]).all()

"""Every export reads back to the same validity for every team of every task space, and names bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from capreq.allocate import paper_model
from capreq.config import load_config
from capreq.errors import DataError
from capreq.export import FORMATS, PlannerProblem, export_problem, read_export
from capreq.model import CapabilityModel
from capreq.trials import task_space
from tests.helpers import CASE_STUDY

SUFFIX = {"itags": ".json", "strata": ".npz", "lp": ".lp", "json": ".json"}


def boundary_model() -> CapabilityModel:
    """The paper's A with each task's b set to the capability of one team exactly: teams on the boundary.

    Thirds and sevenths do not print exactly in decimal, so a format that loses digits turns some
    of these boundary teams invalid.
    """
    config = load_config(CASE_STUDY)
    paper = paper_model(config)
    cap = paper.A / np.array([[3.0], [7.0], [1.0], [3.0], [7.0]])
    teams = np.array([[1, 2, 0, 0, 0], [0, 0, 0, 2, 1], [0, 0, 0, 1, 2], [0, 0, 0, 1, 3], [0, 1, 0, 1, 0]])
    req = cap @ teams.T.astype(float)
    return CapabilityModel(paper.agent_types, paper.capabilities, paper.tasks, cap, req)


@pytest.fixture(scope="module")
def spaces() -> list[np.ndarray]:
    """Every team of every task space of the case study (its sampling limits)."""
    config = load_config(CASE_STUDY)
    return [task_space(config, task).enumerate() for task in config.tasks]


@pytest.mark.parametrize("fmt", [*FORMATS, "mps"])
@pytest.mark.parametrize("which", ["paper", "boundary"])
def test_every_team_keeps_its_validity(
    tmp_path: Path, spaces: list[np.ndarray], fmt: str, which: str
) -> None:
    model = paper_model(load_config(CASE_STUDY)) if which == "paper" else boundary_model()
    problem = PlannerProblem(model, fleet=(4, 3, 2, 1, 0))
    kind = "lp" if fmt == "mps" else fmt
    path = export_problem(problem, tmp_path / f"problem{'.mps' if fmt == 'mps' else SUFFIX[fmt]}", kind)
    back = read_export(path, kind)
    assert back.model.agent_types == model.agent_types
    assert back.model.capabilities == model.capabilities and back.model.tasks == model.tasks
    assert back.fleet == problem.fleet
    n_valid = 0
    for i, teams in enumerate(spaces):
        expected = problem.valid(teams, i)
        assert np.array_equal(back.valid(teams, i), expected), model.tasks[i]
        n_valid += int(expected.sum())
    assert 0 < n_valid < sum(len(t) for t in spaces)  # both kinds of team are checked


@pytest.mark.parametrize("fmt", FORMATS)
def test_no_fleet_reads_back_as_none(tmp_path: Path, fmt: str) -> None:
    model = CapabilityModel(
        ("scout", "lifter"), ("P", "ML"), ("look", "fetch"), [[1, 0.5], [0, 1]], [[1, 0], [0, 2]]
    )
    back = read_export(export_problem(PlannerProblem(model), tmp_path / f"p{SUFFIX[fmt]}", fmt), fmt)
    assert back.fleet is None
    assert np.array_equal(back.model.A, model.A) and np.array_equal(back.model.b, model.b)


def test_the_formats_lay_out_the_matrices_as_their_planners_expect(tmp_path: Path) -> None:
    model = CapabilityModel(
        ("scout", "lifter"), ("P", "ML"), ("look", "fetch"), [[1, 0.5], [0, 1]], [[1, 0], [0, 2]]
    )
    problem = PlannerProblem(model, fleet=(2, 3))
    itags = json.loads(export_problem(problem, tmp_path / "i.json", "itags").read_text())
    assert itags["species"][1] == {"name": "lifter", "traits": [0.5, 1.0], "count": 3}  # A's column
    assert itags["tasks"][1] == {"name": "fetch", "desired_traits": [0.0, 2.0]}  # b's column
    with np.load(export_problem(problem, tmp_path / "s.npz", "strata")) as strata:
        assert np.array_equal(strata["Q"], model.A.T) and np.array_equal(strata["Y_star"], model.b.T)
        assert strata["fleet"].tolist() == [2, 3]
    lp = export_problem(problem, tmp_path / "p.lp", "lp").read_text()
    assert "ML.fetch: +0.5 y.lifter.fetch" not in lp  # the lifter's ML is 1, the scout has none
    assert "ML.fetch: +1 y.lifter.fetch >= +2" in lp


def test_bad_files_are_named(tmp_path: Path) -> None:
    model = CapabilityModel(("scout bot",), ("P",), ("look",), [[1.0]], [[1.0]])
    with pytest.raises(DataError, match="agent type 'scout bot'"):
        export_problem(PlannerProblem(model), tmp_path / "p.lp", "lp")
    with pytest.raises(DataError, match=r"\.txt"):
        export_problem(PlannerProblem(model), tmp_path / "p.txt", "lp")
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "itags-traits", "traits": ["P"], "species": []}')
    with pytest.raises(DataError, match=r"broken\.json: missing field 'tasks'"):
        read_export(broken, "itags")
    with pytest.raises(DataError, match=r"broken\.json: not a NumPy"):
        read_export(broken, "strata")
    with pytest.raises(DataError, match="fleet has 2 counts"):
        PlannerProblem(model, fleet=(1, 2))

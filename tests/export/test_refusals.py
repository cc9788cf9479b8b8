"""What no planner can use is refused before anything is written, naming where it is."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from capreq.cli import app
from capreq.errors import DataError
from capreq.export import FORMATS, PlannerProblem, export_problem, read_capreq
from capreq.model import CapabilityModel

OUT = {"itags": "p.json", "strata": "p.npz", "lp": "p.lp", "json": "c.json"}


def small_model(b: list[list[float]] | None = None, a: list[list[float]] | None = None) -> CapabilityModel:
    """Two types, two capabilities, three tasks."""
    return CapabilityModel(
        ("scout", "lifter"),
        ("P", "ML"),
        ("look", "fetch", "carry"),
        a if a is not None else [[1.0, 0.5], [0.0, 1.0]],
        b if b is not None else [[1.0, 0.0, 0.5], [0.0, 2.0, 1.0]],
    )


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize(
    ("b", "a", "message"),
    [
        ([[np.inf, 0.0, 0.5], [0.0, 2.0, 1.0]], None, r"b\[P, look\] = inf: not a finite requirement"),
        ([[1.0, 0.0, 0.5], [0.0, np.nan, 1.0]], None, r"b\[ML, fetch\] = nan: not a finite"),
        ([[1.0, 0.0, 0.5], [0.0, 2.0, -1.0]], None, r"b\[ML, carry\] = -1: negative"),
        (None, [[1.0, -0.5], [0.0, 1.0]], r"A\[P, lifter\] = -0.5: negative \(capability 'P' of agent type"),
    ],
)
def test_non_finite_or_negative_entries_are_refused_in_every_format(
    tmp_path: Path, fmt: str, b: list | None, a: list | None, message: str
) -> None:
    target = tmp_path / OUT[fmt]
    with pytest.raises(DataError, match=message):
        export_problem(PlannerProblem(small_model(b, a)), target, fmt)
    assert not target.exists() and not list(tmp_path.iterdir())


def test_lp_rows_keep_their_names_for_every_task(tmp_path: Path) -> None:
    import highspy

    path = export_problem(PlannerProblem(small_model()), tmp_path / "teams.lp", "lp")
    highs = highspy.Highs()
    highs.setOptionValue("output_flag", False)
    highs.readModel(str(path))
    rows = list(highs.getLp().row_names_)
    assert rows == [f"{c}.{t}" for t in ("look", "fetch", "carry") for c in ("P", "ML")]


def levels_model() -> CapabilityModel:
    """`small_model` whose second agent of each type adds half of what the first does."""
    model = small_model()
    return CapabilityModel(
        model.agent_types,
        model.capabilities,
        model.tasks,
        model.A,
        model.b,
        levels=np.stack([model.A, model.A / 2], axis=2),
    )


def test_a_levels_model_goes_to_json_only_and_keeps_its_features(tmp_path: Path) -> None:
    problem = PlannerProblem(levels_model(), (2, 1))
    for fmt in ("itags", "strata", "lp"):
        with pytest.raises(DataError, match=rf"'levels' model .* cannot be written as {fmt}"):
            export_problem(problem, tmp_path / OUT[fmt], fmt)
    back = read_capreq(export_problem(problem, tmp_path / "c.json", "json"))
    assert back.features == "levels" and back.fleet == (2, 1)
    np.testing.assert_array_equal(back.model.levels, problem.model.levels)
    assert read_capreq(
        export_problem(PlannerProblem(small_model()), tmp_path / "d.json", "json")
    ).features == ("counts")
    assert "features" not in json.loads((tmp_path / "d.json").read_text())  # counts: as before


def export(tmp_path: Path, doc: object, fmt: str = "lp") -> tuple[int, str, Path]:
    """`capreq export` of a model.json holding `doc`: (exit code, output, the default target)."""
    path = tmp_path / "model.json"
    path.write_text(json.dumps(doc))
    run = CliRunner().invoke(app, ["export", str(path), "--format", fmt])
    return (
        run.exit_code,
        " ".join(run.output.split()),
        tmp_path / {"lp": "model.lp", "json": "model.capreq.json"}[fmt],
    )


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ([small_model().to_dict()], "model.json: not a capreq model.json (a JSON list, not an object"),
        ("A", "model.json: not a capreq model.json (a JSON str"),
        ({"agent_types": ["a"], "A": 3}, "model.json: not a capreq model.json"),
        ({**small_model().to_dict(), "features": "bins"}, "model.json: features 'bins'"),
        (
            {**small_model().to_dict(), "b": [[1.0, 0.0, 0.5], [0.0, float("inf"), 1.0]]},
            "model.json: b[ML, fetch] = inf: not a finite requirement (no valid team of task 'fetch'",
        ),
        (
            levels_model().to_dict(),
            "'levels' model (model.json \"features\": 'levels')",
        ),
    ],
)
def test_the_command_names_a_model_it_cannot_export_with_exit_2(
    tmp_path: Path, doc: object, message: str
) -> None:
    code, output, target = export(tmp_path, doc)
    assert code == 2 and message in output and "Traceback" not in output, output
    assert not target.exists()


def test_the_command_writes_a_levels_model_as_json(tmp_path: Path) -> None:
    code, output, target = export(tmp_path, levels_model().to_dict(), "json")
    assert code == 0, output
    assert json.loads(target.read_text())["features"] == "levels"

"""`capreq view ...` and `capreq figures` on a tiny experiment folder: what they write is what is there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from capreq.allocate import solve_allocation
from capreq.allocate._scenario import build_problem
from capreq.cli import app
from capreq.config import load_config
from capreq.io import write_json
from capreq.model import CapabilityModel
from capreq.trials._record import TrialEvent, TrialRecord
from capreq.trials.trace._write import write_trial_mcap
from capreq.viz import read_recording
from capreq.viz._recording import latest

CONFIG = {
    "experiment": "tiny",
    "seed": 3,
    "agent_types": [
        {"name": "scout", "speed_mps": 0.5, "perception_range_m": 1.5},
        {
            "name": "lifter",
            "speed_mps": 0.25,
            "perception_range_m": 1.0,
            "manipulation": "light",
            "pick_time_s": {"light": 5.0},
        },
    ],
    "tasks": [
        {"name": "explore", "kind": "explore", "threshold_s": 100},
        {"name": "pick", "kind": "pick_light", "threshold_s": 60, "allowed_types": ["lifter"]},
    ],
    "sampling": {"max_per_type": 2, "max_team_size": 2},
    "learning": {
        "capabilities": ["P", "M"],
        "capability_mask": {"P": ["scout", "lifter"], "M": ["lifter"]},
        "requirement_mask": {"explore": ["P"], "pick": ["M"]},
    },
    "allocation": {
        "area_m": 30,
        "depot": [15.0, 0.0],
        "task_locations": {"explore": [5.0, 20.0], "pick": [25.0, 20.0]},
        "fleet": 2,
        "energy_limit": 500.0,
        "solver": "highs",
        "time_limit_s": 20,
    },
}
runner = CliRunner()


def trial(counts: tuple[int, int], index: int, steps: int = 6) -> TrialRecord:
    """A short made-up trial of a team (scouts first, then lifters, as the simulator orders robots)."""
    types = ("scout",) * counts[0] + ("lifter",) * counts[1]
    poses = np.zeros((steps, len(types), 3))
    poses[:, :, 0] = np.arange(steps)[:, None] * 0.5 + np.arange(len(types))[None, :]
    poses[:, :, 1] = 1.0 + index
    return TrialRecord(
        task="explore",
        kind="explore",
        team_counts=counts,
        robot_types=types,
        trial=index,
        seed=100 + index,
        completed=True,
        completion_s=2.5,
        times=np.arange(steps) * 0.5,
        poses=poses,
        coverage=np.linspace(0, 1, steps),
        events=(TrialEvent(2.5, -1, "done", "explore"),),
    )


@pytest.fixture()
def experiment(tmp_path: Path) -> Path:
    """A config file whose experiment folder holds two traces, labels, a model and a plan report."""
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump({**CONFIG, "data_dir": str(tmp_path / "data")}))
    config = load_config(path)
    exp = config.experiment_dir()
    for index in range(2):
        write_trial_mcap(trial((1, 1), index), exp / "traces" / "explore" / "1-1" / f"{index}.mcap", {})
    model = CapabilityModel(
        ("scout", "lifter"),
        ("P", "M"),
        ("explore", "pick"),
        np.array([[1.0, 1.0], [0.0, 1.0]]),
        np.array([[1.0, 0.0], [0.0, 1.0]]),
    )
    model.to_json(exp / "model.json")
    pd.DataFrame(
        {
            "task": ["explore", "explore", "pick"],
            "team_id": ["1-0", "0-1", "0-1"],
            "scout": [1, 0, 0],
            "lifter": [0, 1, 1],
            "valid": [True, True, False],
        }
    ).to_parquet(exp / "labels.parquet")
    problem, _ = build_problem(config, model)
    result = solve_allocation(problem, solver="highs", time_limit_s=20)
    write_json(result.to_dict(), exp / "allocation_report.json")
    starts = np.asarray(result.start_times)
    pd.DataFrame(
        {
            "task": ["explore", "pick"],
            "start_s": starts,
            "finish_s": starts + np.array([90.0, 70.0]),
            "duration_s": [90.0, 70.0],
            "threshold_s": [100.0, 60.0],
            "met": [True, False],
        }
    ).to_parquet(exp / "execution.parquet")
    return path


def test_view_trial_writes_every_trial_of_the_team_with_its_mcap(experiment: Path) -> None:
    result = runner.invoke(app, ["view", "trial", "explore", "1,1", "--config", str(experiment)])
    assert result.exit_code == 0, result.output
    out = experiment.parent / "data" / "tiny" / "views" / "trial_explore_1-1.rrd"
    assert f"wrote {out}" in result.output
    rows = read_recording(out)
    for index in range(2):
        record = trial((1, 1), index)
        moving = [
            r.values["Points2D:positions"]
            for r in rows[f"/explore/1-1/trial_{index}/map/robots"]
            if "Points2D:positions" in r.values
        ]
        np.testing.assert_allclose(moving[-1], record.poses[-1, :, :2], atol=1e-5)
        assert any(e.startswith(f"/explore/1-1/trial_{index}/mcap/robots/") for e in rows)


def test_view_trial_names_what_is_missing(experiment: Path) -> None:
    one = runner.invoke(
        app,
        [
            "view",
            "trial",
            "explore",
            "1-1",
            "1",
            "-c",
            str(experiment),
            "--no-mcap",
            "-o",
            str(experiment.parent / "one.rrd"),
        ],
    )
    assert one.exit_code == 0, one.output
    rows = read_recording(experiment.parent / "one.rrd")
    assert "/explore/1-1/trial_1/map/robots" in rows and "/explore/1-1/trial_0/map/robots" not in rows
    assert not any("/mcap" in e for e in rows)
    missing = runner.invoke(app, ["view", "trial", "explore", "2-0", "-c", str(experiment)])
    assert missing.exit_code == 2 and "teams with traces: 1-1" in missing.output
    unknown = runner.invoke(app, ["view", "trial", "swim", "1-1", "-c", str(experiment)])
    assert unknown.exit_code == 2 and "unknown task 'swim'" in unknown.output
    listing = runner.invoke(app, ["view", "trial", "explore", "-c", str(experiment)])
    assert listing.exit_code == 0 and "1-1" in listing.output and "traces" in listing.output
    bad_team = runner.invoke(app, ["view", "trial", "explore", "1-1-1", "-c", str(experiment)])
    assert bad_team.exit_code != 0 and "expected 2" in bad_team.output


def test_view_model_and_plan_write_their_recordings_apart_from_the_stages(experiment: Path) -> None:
    rec_dir = experiment.parent / "data" / "tiny" / "views"
    stage_dir = experiment.parent / "data" / "tiny" / "recordings"
    stage_dir.mkdir(exist_ok=True)
    (stage_dir / "model.rrd").write_bytes(b"the visualize stage's")
    model = runner.invoke(app, ["view", "model", "-c", str(experiment)])
    assert model.exit_code == 0, model.output
    rows = read_recording(rec_dir / "model.rrd")
    np.testing.assert_allclose(latest(rows, "/model/A", "Tensor:data")[0]["buffer"], [1, 1, 0, 1])
    np.testing.assert_allclose(
        latest(rows, "/model/teams/explore/plane/by_label", "Points2D:positions"), [[1, 1], [1, 1]]
    )  # total P, team size
    plan = runner.invoke(app, ["view", "plan", "-c", str(experiment)])
    assert plan.exit_code == 0, plan.output
    rows = read_recording(rec_dir / "plan.rrd")
    routes = [e for e in rows if e.startswith("/plan/map/routes/")]
    assert routes, "the plan sends agents"
    for entity in routes:
        strip = latest(rows, entity, "LineStrips2D:strips")[0]
        assert strip[0] == strip[-1] == [15.0, 0.0]  # from the depot, back to it
    labels = latest(rows, "/plan/map/teams", "Points2D:labels")
    assert labels[0].startswith("explore:\n") and labels[1].startswith("pick:\n")
    assert "lifter" in labels[1]  # only a lifter can pick
    assert sorted(p.name for p in stage_dir.iterdir()) == ["model.rrd"]  # the stage's, untouched
    assert (stage_dir / "model.rrd").read_bytes() == b"the visualize stage's"


def test_view_plan_without_an_allocation_report_says_so(experiment: Path) -> None:
    (experiment.parent / "data" / "tiny" / "allocation_report.json").unlink()
    result = runner.invoke(app, ["view", "plan", "-c", str(experiment)])
    assert result.exit_code == 2 and "run the allocate stage first" in result.output


def test_view_evaluation_and_refusing_spawn_with_web(tmp_path: Path) -> None:
    pd.DataFrame(
        {
            "case": [0, 1],
            "seed": [0, 0],
            "mode": ["entire"] * 2,
            "method": ["paper"] * 2,
            "error": [0.02, 0.01],
            "fit_s": [0.1, 0.2],
        }
    ).to_parquet(tmp_path / "evaluation.parquet")
    result = runner.invoke(app, ["view", "evaluation", str(tmp_path)])
    assert result.exit_code == 0, result.output
    rows = read_recording(tmp_path / "recordings" / "evaluation.rrd")
    means = [r.values["Scalars:scalars"][0] for r in rows["/evaluation/error_pct/entire_paper"] if r.times]
    np.testing.assert_allclose(means, [2.0, 1.0])
    both = runner.invoke(app, ["view", "evaluation", str(tmp_path), "--spawn", "--web"])
    assert both.exit_code != 0 and "choose one" in both.output
    missing = runner.invoke(app, ["view", "evaluation", str(tmp_path / "nowhere")])
    assert missing.exit_code == 2 and "evaluation table not found" in missing.output


def test_figures_command_draws_into_the_report_folder(experiment: Path) -> None:
    exp = experiment.parent / "data" / "tiny"
    result = runner.invoke(app, ["figures", str(exp), "--config", str(experiment)])
    assert result.exit_code == 0, result.output
    for name in ("model_heatmaps", "model_boundaries", "plan_map"):
        path = exp / "report" / f"{name}.png"
        assert f"{name}: {path}" in result.output
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    empty = runner.invoke(app, ["figures", str(experiment.parent)])
    assert empty.exit_code == 2 and "nothing to draw" in empty.output


def test_spawn_without_a_display_points_to_web(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    pd.DataFrame(
        {"case": [0], "seed": [0], "mode": ["entire"], "method": ["paper"], "error": [0.0], "fit_s": [0.1]}
    ).to_parquet(tmp_path / "evaluation.parquet")
    result = runner.invoke(app, ["view", "evaluation", str(tmp_path), "--spawn"])
    assert result.exit_code == 1 and "use --web instead" in result.output
    assert (tmp_path / "recordings" / "evaluation.rrd").exists()  # written before the viewer is tried

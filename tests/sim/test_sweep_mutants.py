"""The simulate stage on its own: what the digest holds, each bad team row, progress, the trials table.

Known answers for each rule of `capreq.sim._sweep` that a one-line bug would change (mutation
testing, docs/development.md). A plain-function evaluator stands in for the simulator.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from capreq.config import ExperimentConfig, TaskConfig, parse_config
from capreq.errors import ConfigError, DataError
from capreq.io import file_digest, object_digest
from capreq.sim import _rounds as rounds
from capreq.sim import _sweep as sweep
from capreq.sim._sweep import run_sweep, sim_digest, trials_frame, validate_teams
from capreq.sim._worker import trial_seed
from tests.sim.test_sweep import raw_config, teams_table


def timed(task: TaskConfig, team: dict[str, int], seed: int) -> float | None:
    """An evaluator: 10 s per agent of type a (the threshold is 60 s), not completed without one."""
    return 10.0 * team["a"] if team["a"] else None


def _config(**sim: object) -> ExperimentConfig:
    return parse_config(raw_config(**sim))


def test_the_digest_holds_the_physics_code_seed_sim_settings_types_kinds_and_evaluator() -> None:
    config = _config()
    sim = config.sim.model_dump(mode="json")
    for key in ("workers", "log_traces", "trials"):
        del sim[key]
    expected = {
        "version": "1",
        "code": sweep.physics_code_digest(),
        "seed": 3,
        "sim": sim,
        "agent_types": [a.model_dump(mode="json") for a in config.agent_types],
        "tasks": {"look": "explore", "grab": "pick_light"},
        "evaluator": "cmd: ./rig",
    }
    assert sim_digest(config, "cmd: ./rig") == object_digest(expected)
    assert sim_digest(config) == object_digest({**expected, "evaluator": None})
    here = Path(sweep.__file__).resolve().parent
    names = ["_engine.py", "_state.py", "_strategy.py", "_behaviours.py", "_world.py"]
    assert sweep.physics_code_digest() == object_digest([file_digest(here / n) for n in names])


def test_the_digest_ignores_workers_traces_trial_count_and_thresholds_but_not_the_rest() -> None:
    base = sim_digest(_config())
    assert sim_digest(_config(workers=2, log_traces=True, trials=9)) == base
    raw = raw_config()
    raw["tasks"][0]["threshold_s"] = 5
    assert sim_digest(parse_config(raw)) == base
    raw = raw_config()
    raw["seed"] = 4
    assert sim_digest(parse_config(raw)) != base
    assert sim_digest(_config(message_loss=0.5)) != base


def test_an_evaluator_is_named_by_its_spelling_or_module_and_qualname() -> None:
    assert sweep._evaluator_name(None) is None
    assert sweep._evaluator_name("cmd: ./rig {seed}") == "cmd: ./rig {seed}"
    assert sweep._evaluator_name(timed) == f"{__name__}:timed"

    class Odd:
        def __repr__(self) -> str:
            return "odd"

    odd = Odd()
    assert sweep._evaluator_name(odd) == f"{__name__}:odd"  # an instance has a module, no qualname
    assert sweep._evaluator_name(3) == "?:3"  # neither


@pytest.mark.parametrize(
    ("counts", "team"),
    [((float("nan"), 1.0), "nan-1"), ((1.5, 0.0), "1.5-0"), ((-1.0, 2.0), "-1-2"), ((0.0, 0.0), "0-0")],
)
def test_counts_must_be_non_negative_integers_with_an_agent(counts: tuple[float, float], team: str) -> None:
    rows = pd.DataFrame(
        {"task": ["look", "look"], "team_id": ["1-0", team], "a": [1.0, counts[0]], "b": [0.0, counts[1]]}
    )
    with pytest.raises(DataError) as caught:
        validate_teams(_config(), rows)
    shown = [float(c) for c in counts]
    assert (
        str(caught.value)
        == f"teams row 1 (look): counts {shown} must be non-negative integers with at least one agent"
    )


def test_each_bad_team_row_is_named_with_its_row_and_task() -> None:
    config = _config()
    with pytest.raises(DataError, match=r"^teams table: missing column\(s\) \['task', 'a'\]$"):
        validate_teams(config, pd.DataFrame({"team_id": ["1-0"], "b": [0]}))
    with pytest.raises(ConfigError) as caught:
        validate_teams(config, teams_table([("look", (1, 0)), ("fly", (1, 0))]))
    assert str(caught.value) == "teams row 1: unknown task 'fly'; known: ['look', 'grab']"
    with pytest.raises(ConfigError) as caught:
        validate_teams(config, teams_table([("grab", (0, 1)), ("grab", (2, 1))]))
    assert str(caught.value) == (
        "teams row 1: team 2-1 has ['a'], which task 'grab' does not allow (allowed_types: ['b'])"
    )
    with pytest.raises(DataError) as caught:
        validate_teams(config, teams_table([("look", (1, 0))]).assign(team_id="0-1"))
    assert str(caught.value) == "teams row 0: team_id '0-1' does not match counts 1-0"
    validate_teams(config, teams_table([("look", (0, 2)), ("grab", (0, 1)), ("look", (3, 0))]))


def test_the_sweep_checks_the_simulation_with_the_evaluator_it_will_use(tmp_path: Path) -> None:
    raw = raw_config()
    raw["tasks"][1]["kind"] = "pick_heavy"  # nobody lifts heavy blocks: every simulated trial fails
    config = parse_config(raw)
    teams = teams_table([("grab", (0, 1))])
    with pytest.raises(ConfigError, match="heavy"):
        run_sweep(config, teams, tmp_path / "sim")
    trials = run_sweep(config, teams, tmp_path / "eval", evaluator=timed)
    assert trials["completion_s"].isna().all() and len(trials) == 1  # a first failure decides


def test_progress_counts_every_trial_then_what_ran_when_teams_stop_early(tmp_path: Path) -> None:
    config = _config(trials=5, evaluator=f"{__name__}:timed")
    teams = teams_table([("look", (1, 0)), ("look", (1, 0)), ("look", (0, 1)), ("grab", (0, 1))])
    calls: list[tuple[int, int]] = []
    trials = run_sweep(config, teams, tmp_path, progress=lambda done, total: calls.append((done, total)))
    # 3 distinct teams x 5: 1-0 meets every time (4 trials decide), 0-1 never completes (2 decide)
    assert calls == [(0, 15), *[(d, 15) for d in range(1, 9)], (8, 8)]
    assert len(trials) == 8 and trials["team_id"].tolist() == [
        "0-1",
        "0-1",
        "1-0",
        "1-0",
        "1-0",
        "1-0",
        "0-1",
        "0-1",
    ]
    again: list[tuple[int, int]] = []
    run_sweep(config, teams, tmp_path, progress=lambda done, total: again.append((done, total)))
    assert again == [(8, 15), (8, 8)]  # everything reused


def test_a_fixed_sweep_reports_no_last_call_when_every_trial_ran(tmp_path: Path) -> None:
    raw = raw_config(trials=2, evaluator=f"{__name__}:timed")
    raw["labeling"] = {"sequential": "none"}
    calls: list[tuple[int, int]] = []
    run_sweep(
        parse_config(raw), teams_table([("look", (0, 1))]), tmp_path, progress=lambda *c: calls.append(c)
    )
    assert calls == [(0, 2), (1, 2), (2, 2)]


def test_an_evaluator_argument_replaces_the_configs_and_writes_no_traces(tmp_path: Path) -> None:
    config = _config(trials=1, log_traces=True, evaluator="cmd: false")
    trials = run_sweep(config, teams_table([("look", (2, 0))]), tmp_path, evaluator=timed)
    assert trials["completion_s"].tolist() == [20.0] and trials["trace"].tolist() == [""]
    assert trials["seed"].tolist() == [trial_seed(3, "look", "2-0", 0)]
    assert not (tmp_path / "traces").exists()
    simulated = run_sweep(
        _config(trials=1, log_traces=True), teams_table([("look", (2, 0))]), tmp_path / "sim"
    )
    assert simulated["trace"].tolist() == ["traces/look/2-0/0.mcap"]
    assert (tmp_path / "sim" / "traces/look/2-0/0.mcap").exists()


def _row(task: str, team: str, trial: int, completion: float | None) -> dict:
    counts = [int(c) for c in team.split("-")]
    return {
        "task": task,
        "team_id": team,
        "counts": counts,
        "trial": trial,
        "seed": 10 + trial,
        "completion_s": completion,
        "completed": completion is not None,
        "failure": "" if completion is not None else "time cap",
        "trace": "",
    }


def test_the_trials_table_is_in_config_task_order_then_team_then_trial() -> None:
    rows = [
        _row("grab", "0-1", 0, 4.0),
        _row("look", "2-0", 1, None),
        _row("look", "1-0", 0, 3.0),
        _row("look", "2-0", 0, 5),
    ]
    frame = trials_frame(_config(), rows)
    assert frame[["task", "team_id", "trial"]].values.tolist() == [
        ["look", "1-0", 0],
        ["look", "2-0", 0],
        ["look", "2-0", 1],
        ["grab", "0-1", 0],
    ]
    assert list(frame.index) == [0, 1, 2, 3]
    numeric = ["a", "b", "trial", "seed", "completion_s", "completed"]
    assert frame[numeric].dtypes.astype(str).tolist() == ["int64"] * 4 + ["float64", "bool"]
    assert math.isnan(frame.loc[2, "completion_s"]) and frame.loc[1, "completion_s"] == 5.0
    assert frame["completed"].tolist() == [True, True, False, True]
    assert frame["a"].tolist() == [1, 2, 2, 0] and frame["seed"].tolist() == [10, 10, 11, 10]
    assert frame["failure"].tolist() == ["", "", "time cap", ""]
    empty = trials_frame(_config(), [])
    assert list(empty.columns) == list(frame.columns) and len(empty) == 0


def test_repeated_team_rows_run_once() -> None:
    teams = teams_table([("look", (1, 0)), ("look", (1, 0)), ("grab", (0, 1)), ("look", (0, 1))])
    assert list(sweep._unique_teams(_config(), teams)) == [
        ("look", "1-0", (1, 0)),
        ("grab", "0-1", (0, 1)),
        ("look", "0-1", (0, 1)),
    ]


def test_rows_carry_the_digest_of_the_evaluator_that_ran_them(tmp_path: Path) -> None:
    config = _config(trials=1)
    run_sweep(config, teams_table([("look", (2, 0))]), tmp_path, evaluator=timed)
    stored = json.loads((tmp_path / "trials.d/look/2-0/0.json").read_text())
    assert stored["digest"] == sim_digest(config, timed) != sim_digest(config)


def test_the_workers_argument_reaches_the_rounds(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    asked: list[int] = []
    monkeypatch.setattr(rounds, "capped_workers", lambda n: asked.append(n) or 1)
    run_sweep(
        _config(trials=1, workers=1), teams_table([("look", (2, 0))]), tmp_path, workers=2, evaluator=timed
    )
    assert asked == [2]


def test_team_rows_differing_only_in_other_columns_run_once() -> None:
    teams = teams_table([("look", (1, 0)), ("look", (1, 0))]).assign(source=["sampled", "proposed"])
    assert list(sweep._unique_teams(_config(), teams)) == [("look", "1-0", (1, 0))]


def test_integer_count_columns_are_read_as_numbers_like_float_ones() -> None:
    with pytest.raises(DataError, match=r"counts \[-1.0, 2.0\] must be"):
        validate_teams(_config(), teams_table([("look", (-1, 2))]))

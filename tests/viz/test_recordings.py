"""rerun recordings, read back: the entities and values logged are the ones computed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from capreq.allocate import AllocationProblem, AllocationResult
from capreq.errors import DataError
from capreq.model import CapabilityModel
from capreq.status import SolverStatus
from capreq.trials._record import Block, TrialEvent, TrialRecord
from capreq.trials.trace import write_trial_mcap
from capreq.viz import (
    log_evaluation,
    log_model,
    log_plan,
    log_trial,
    log_trial_mcap,
    log_trials,
    model_blueprint,
    plan_blueprint,
    read_recording,
    save_recording,
    trial_blueprint,
)
from capreq.viz._recording import latest
from capreq.viz._style import INVALID_RGB, VALID_RGB, type_colors

TYPES = ("scout", "lifter", "lifter")


def rgb(packed: int) -> tuple[int, int, int]:
    """rerun stores colours as 0xRRGGBBAA."""
    return ((packed >> 24) & 255, (packed >> 16) & 255, (packed >> 8) & 255)


def timed(rows: dict, entity: str, component: str) -> list:
    """The values of `component` at `entity`, in time order (static rows skipped)."""
    return [r.values[component] for r in rows[entity] if r.times and component in r.values]


def make_record(trial: int = 0, steps: int = 8) -> TrialRecord:
    """Three robots on straight lines, a light block picked at 2 s, a hidden one found at 3 s."""
    times = np.arange(steps) * 0.5
    poses = np.zeros((steps, 3, 3))
    for r in range(3):
        poses[:, r, 0] = 1.0 + r + 0.1 * np.arange(steps) + 0.01 * trial
        poses[:, r, 1] = 0.5 * r + 0.2 * np.arange(steps)
        poses[:, r, 2] = 0.1 * r
    events = (
        TrialEvent(1.0, 1, "claimed", "block 0"),
        TrialEvent(1.5, 1, "pick_failed", "block 0"),
        TrialEvent(2.0, 1, "picked", "block 0"),
        TrialEvent(3.0, 0, "found", "block 1"),
        TrialEvent(3.5, -1, "done", "pick_light"),
    )
    return TrialRecord(
        task="pick",
        kind="find_and_pick",
        team_counts=(1, 2),
        robot_types=TYPES,
        trial=trial,
        seed=11 + trial,
        completed=True,
        completion_s=3.5,
        region_m=(6.0, 6.0),
        times=times,
        poses=poses,
        coverage=np.linspace(0.1, 0.8, steps),
        blocks=(Block("light", 2.0, 2.0), Block("light", 4.0, 5.0, hidden=True)),
        events=events,
    )


def test_trial_recording_holds_robots_paths_coverage_events(tmp_path: Path) -> None:
    record = make_record()
    path = save_recording(tmp_path / "trial.rrd", lambda rec: trial_blueprint([log_trial(rec, record)]))
    rows = read_recording(path)
    robots = [r for r in rows["/trial/map/robots"] if "Points2D:positions" in r.values]
    assert len(robots) == len(record.times)
    for step, row in enumerate(robots):
        assert row.times["trial_time"] == pd.Timedelta(seconds=record.times[step])
        np.testing.assert_allclose(row.values["Points2D:positions"], record.poses[step, :, :2], atol=1e-6)
    colours = [rgb(c) for c in latest(rows, "/trial/map/robots", "Points2D:colors")]
    assert colours[1] == colours[2] != colours[0]  # coloured by agent type
    assert colours[0] == type_colors(TYPES)["scout"]
    assert latest(rows, "/trial/map/robots", "Points2D:labels") == ["0 scout", "1 lifter", "2 lifter"]
    strips = latest(rows, "/trial/map/paths", "LineStrips2D:strips")
    assert len(strips) == 3
    np.testing.assert_allclose(strips[2], record.poses[:, 2, :2], atol=1e-6)
    coverage = timed(rows, "/trial/coverage", "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(coverage), record.coverage, atol=1e-6)
    events = rows["/trial/events"]
    assert [r.values["TextLog:level"][0] for r in events] == ["INFO", "WARN", "INFO", "INFO", "INFO"]
    assert "1 lifter: picked (block 0)" in events[2].values["TextLog:text"][0]
    assert latest(rows, "/trial/map/region", "Boxes2D:half_sizes") == [[3.0, 3.0]]
    assert "completed in **3.5 s**" in latest(rows, "/trial/summary", "TextDocument:text")[0]


def test_trial_blocks_vanish_when_picked_and_show_when_found(tmp_path: Path) -> None:
    record = make_record()
    rows = read_recording(save_recording(tmp_path / "b.rrd", lambda rec: log_trial(rec, record) and None))
    states = {r.times["trial_time"].total_seconds(): r.values for r in rows["/trial/map/blocks"]}
    assert sorted(states) == [0.0, 2.0, 3.0]
    assert len(states[0.0]["Points2D:positions"]) == 2
    assert states[0.0]["Points2D:labels"] == ["0 light", "1 light (hidden)"]
    assert states[2.0]["Points2D:positions"] == [[4.0, 5.0]]  # block 0 picked
    assert states[3.0]["Points2D:labels"] == ["1 light"]  # block 1 found


def test_type_colours_stay_the_same_across_trials_of_one_recording(tmp_path: Path) -> None:
    first = make_record()
    second = TrialRecord(**{**first.__dict__, "robot_types": ("lifter", "newcomer", "scout")})

    def build(rec):
        log_trial(rec, first, "a")
        log_trial(rec, second, "b")

    rows = read_recording(save_recording(tmp_path / "c.rrd", build))
    a = [rgb(c) for c in latest(rows, "/a/map/robots", "Points2D:colors")]
    b = [rgb(c) for c in latest(rows, "/b/map/robots", "Points2D:colors")]
    assert b[0] == a[1] and b[2] == a[0]  # lifter and scout keep their colours
    assert b[1] not in (a[0], a[1])


def test_trials_side_by_side_get_their_own_prefix_and_a_blueprint(tmp_path: Path) -> None:
    records = [make_record(trial) for trial in range(3)]

    def build(rec):
        return trial_blueprint(log_trials(rec, records, "pick/1-2"), title="pick 1-2")

    path = save_recording(tmp_path / "team.rrd", build)
    rows = read_recording(path)
    for trial in range(3):
        positions = [
            r.values["Points2D:positions"]
            for r in rows[f"/pick/1-2/trial_{trial}/map/robots"]
            if "Points2D:positions" in r.values
        ]
        np.testing.assert_allclose(positions[0], records[trial].poses[0, :, :2], atol=1e-6)
    from rerun.chunk import RrdReader

    assert RrdReader(path).blueprints(), "the recording carries its default layout"


def test_mcap_import_lands_on_the_trial_time_line(tmp_path: Path) -> None:
    record = make_record()
    write_trial_mcap(record, tmp_path / "t.mcap", {"task": "pick"})
    path = save_recording(
        tmp_path / "m.rrd", lambda rec: log_trial_mcap(rec, tmp_path / "t.mcap", "trial") and None
    )
    rows = read_recording(path)
    # The overlay read back from the MCAP, and the native import below it, on one time line.
    overlay = timed(rows, "/trial/map/robots", "Points2D:positions")
    np.testing.assert_allclose(overlay[-1], record.poses[-1, :, :2], atol=1e-5)
    poses = [e for e in rows if e.startswith("/trial/mcap/robots/") and e.endswith("/pose")]
    assert len(poses) == 3
    native = [r for r in rows[sorted(poses)[1]] if "trial_time" in r.times]
    assert len(native) == len(record.times)
    assert native[-1].times["trial_time"] == pd.Timedelta(seconds=record.times[-1])
    np.testing.assert_allclose(
        native[-1].values["InstancePoses3D:translations"][0][:2], record.poses[-1, 1, :2], atol=1e-5
    )


def small_model() -> CapabilityModel:
    """Two capabilities, two agent types, two tasks (one needs both, one needs only the first)."""
    return CapabilityModel(
        ("a", "b"),
        ("P", "M"),
        ("both", "only_p"),
        np.array([[1.0, 2.0], [0.0, 1.0]]),
        np.array([[2.0, 3.0], [1.0, 0.0]]),
    )


def small_labels() -> pd.DataFrame:
    rows = [
        ("both", 2, 0, False),
        ("both", 0, 1, True),
        ("both", 1, 1, True),
        ("both", 1, 0, True),
        ("only_p", 3, 0, True),
        ("only_p", 0, 1, False),
    ]
    return pd.DataFrame(
        [{"task": t, "team_id": f"{a}-{b}", "a": a, "b": b, "valid": v} for t, a, b, v in rows]
    )


def test_model_recording_holds_a_b_teams_and_errors(tmp_path: Path) -> None:
    model = small_model()

    def build(rec):
        return model_blueprint(model, log_model(rec, model, small_labels()))

    rows = read_recording(save_recording(tmp_path / "model.rrd", build))
    tensor = latest(rows, "/model/A", "Tensor:data")[0]
    assert tensor["shape"] == [2, 2] and tensor["names"] == ["capability", "agent_type"]
    np.testing.assert_allclose(tensor["buffer"], model.A.ravel())
    np.testing.assert_allclose(latest(rows, "/model/b", "Tensor:data")[0]["buffer"], model.b.ravel())
    bars = latest(rows, "/model/capabilities/M", "BarChart:values")[0]
    np.testing.assert_allclose(bars["buffer"], model.A[1])
    # Task "both": x = total P (needs 2), y = total M (needs 1); teams at A @ y.
    xy = latest(rows, "/model/teams/both/plane/by_label", "Points2D:positions")
    np.testing.assert_allclose(xy, [[2, 0], [2, 1], [3, 1], [1, 0]])
    labels = [rgb(c) for c in latest(rows, "/model/teams/both/plane/by_label", "Points2D:colors")]
    assert labels == [INVALID_RGB, VALID_RGB, VALID_RGB, VALID_RGB]
    boundary = latest(rows, "/model/teams/both/plane/boundary", "LineStrips2D:strips")[0]
    assert [2.0, 1.0] in boundary  # the corner (b_P, b_M)
    # Task "only_p": one required capability, so y is the team size and the boundary is x = 3.
    xy = latest(rows, "/model/teams/only_p/plane/by_label", "Points2D:positions")
    np.testing.assert_allclose(xy, [[3, 3], [2, 1]])
    np.testing.assert_allclose(
        np.array(latest(rows, "/model/teams/only_p/plane/boundary", "LineStrips2D:strips")[0])[:, 0],
        [3.0, 3.0],
    )
    # Errors: "both" mislabels 1-0 (predicted invalid, labelled valid) -> 1/4; "only_p" none.
    errors = latest(rows, "/model/errors", "BarChart:values")[0]["buffer"]
    np.testing.assert_allclose(errors, [0.25, 0.0])
    text = latest(rows, "/model/tables", "TextDocument:text")[0]
    assert "| both | 4 | 3 | 2 | 0 | 1 | 0.25 |" in text
    # A 2-D view draws no axes: the plot carries its tick values and axis names (x: P up to 3).
    ticks = latest(rows, "/model/teams/both/plane/ticks", "Points2D:labels")
    assert ticks[:4] == ["0", "1", "2", "3"]
    names = latest(rows, "/model/teams/both/plane/axis_names", "Points2D:labels")
    assert names == ["P →", "↑ M"]


def test_model_labels_with_an_unknown_task_are_named(tmp_path: Path) -> None:
    labels = small_labels().assign(task="nowhere")
    with pytest.raises(DataError, match="nowhere"):
        save_recording(tmp_path / "x.rrd", lambda rec: log_model(rec, small_model(), labels))
    assert not list(tmp_path.iterdir()), "a failed build leaves neither the file nor a temp file"


def plan_standins():
    """Two tasks on a line, one depot; two agent types; one agent of each, routes s->0->1->u, s->1->u."""
    xy = np.array([[10.0, 0.0], [20.0, 0.0], [0.0, 0.0]])  # tasks 0, 1, then the depot (s = u)
    nodes = np.vstack([xy, xy[-1:]])
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    travel = np.stack([dist / 1.0, dist / 2.0])  # type 0 at 1 m/s, type 1 at 2 m/s
    problem = AllocationProblem(
        np.ones((1, 2)),
        np.zeros((1, 2)),
        [1, 1],
        travel,
        np.array([[5.0, 5.0], [5.0, 5.0]]),
        travel_energy=travel,
        energy_limit=[1e3, 1e3],
        agent_types=("walker", "runner"),
        task_names=("near", "far"),
    )
    result = AllocationResult(
        "optimal",
        0.0,
        0.0,
        0.0,
        0.0,
        teams=np.array([[1, 1], [0, 1]]),
        routes=[(0, [2, 0, 1, 3]), (1, [2, 1, 3])],
        start_times=np.array([10.0, 25.0]),
        makespan=50.0,
    )
    execution = pd.DataFrame(
        {
            "task": ["near", "far"],
            "start_s": [10.0, 25.0],
            "finish_s": [14.0, 33.0],
            "duration_s": [4.0, 8.0],
            "threshold_s": [5.0, 6.0],
            "met": [True, False],
        }
    )
    return {"locations": xy, "region_m": 4.0}, problem, result, execution


def test_plan_recording_holds_routes_moving_agents_and_schedule(tmp_path: Path) -> None:
    scenario, problem, result, execution = plan_standins()

    def build(rec):
        return plan_blueprint(log_plan(rec, scenario, problem, result, execution))

    rows = read_recording(save_recording(tmp_path / "plan.rrd", build))
    route0 = latest(rows, "/plan/map/routes/agent_0", "LineStrips2D:strips")[0]
    np.testing.assert_allclose(route0, [[0, 0], [10, 0], [20, 0], [0, 0]])  # s -> near -> far -> u
    route1 = latest(rows, "/plan/map/routes/agent_1", "LineStrips2D:strips")[0]
    np.testing.assert_allclose(route1, [[0, 0], [20, 0], [0, 0]])
    assert latest(rows, "/plan/map/teams", "Points2D:labels") == [
        "near:\n1 x walker",
        "far:\n1 x walker\n1 x runner",  # one line per type: a label near the map's edge stays on it
    ]
    agents = {
        r.times["mission_time"].total_seconds(): np.array(r.values["Points2D:positions"])
        for r in rows["/plan/map/agents"]
        if "Points2D:positions" in r.values
    }
    # The walker reaches "near" at 10 s, works 5 s there, then walks 10 s to "far" (arrives at 25 s).
    np.testing.assert_allclose(agents[10.0][0], [10, 0])
    np.testing.assert_allclose(agents[25.0][0], [20, 0])
    # The runner reaches "far" at 10 s and waits there for the team.
    np.testing.assert_allclose(agents[10.0][1], [20, 0])
    executed = latest(rows, "/plan/schedule/executed", "Boxes2D:half_sizes")
    np.testing.assert_allclose(np.array(executed)[:, 0] * 2, [4.0, 8.0])
    colours = [rgb(c) for c in latest(rows, "/plan/schedule/executed", "Boxes2D:colors")]
    assert colours == [VALID_RGB, INVALID_RGB]
    executed = {
        r.times["mission_time"].total_seconds(): np.array(r.values["Points2D:positions"])
        for r in rows["/plan/map/executed_agents"]
        if "Points2D:positions" in r.values
    }
    # As executed, "near" ran 10-14 s: the walker leaves at 14 s and reaches "far" at 24 s, not 25 s.
    np.testing.assert_allclose(executed[14.0][0], [10, 0])
    np.testing.assert_allclose(executed[24.0][0], [20, 0])
    assert 24.0 not in agents or not np.allclose(agents[24.0][0], [20, 0])
    texts = [r.values["TextLog:text"][0] for r in rows["/plan/events"]]
    assert "[run] far finished after 8.0 s, OVER its 6 s threshold" in texts
    assert "[plan] walker #1 arrives at near" in texts
    assert "[run] walker #1 arrives at far" in texts
    levels = {r.values["TextLog:text"][0]: r.values["TextLog:level"][0] for r in rows["/plan/events"]}
    assert levels["[run] far finished after 8.0 s, OVER its 6 s threshold"] == "WARN"
    verdicts = latest(rows, "/plan/schedule/verdicts", "Points2D:labels")
    assert verdicts == ["4 of 5 s", "8 of 6 s"]


def test_plan_without_a_plan_is_refused(tmp_path: Path) -> None:
    scenario, problem, result, _ = plan_standins()
    result.status = SolverStatus.INFEASIBLE  # has_plan follows the status
    with pytest.raises(DataError, match="infeasible"):
        save_recording(tmp_path / "p.rrd", lambda rec: log_plan(rec, scenario, problem, result))


def test_evaluation_recording_holds_error_and_time_per_case(tmp_path: Path) -> None:
    df = pd.DataFrame(
        {
            "case": [0, 0, 1, 1, 0, 1],
            "seed": [0, 1, 0, 1, 0, 0],
            "mode": ["entire"] * 4 + ["random"] * 2,
            "method": ["paper"] * 6,
            "error": [0.01, 0.03, 0.02, 0.04, 0.05, 0.06],
            "fit_s": [1.0, 3.0, 2.0, 2.0, 0.5, 0.7],
        }
    )
    rows = read_recording(save_recording(tmp_path / "e.rrd", lambda rec: log_evaluation(rec, df) and None))
    series = {
        r.times["case"]: r.values["Scalars:scalars"]
        for r in rows["/evaluation/error_pct/entire_paper"]
        if "Scalars:scalars" in r.values
    }
    np.testing.assert_allclose(series[0], [2.0, 1.0, 3.0])  # mean, min, max in %
    np.testing.assert_allclose(series[1], [3.0, 2.0, 4.0])
    fit = timed(rows, "/evaluation/fit_s/random_paper", "Scalars:scalars")
    np.testing.assert_allclose(fit, [[0.5, 0.5, 0.5], [0.7, 0.7, 0.7]])
    with pytest.raises(DataError, match="fit_s"):
        save_recording(tmp_path / "bad.rrd", lambda rec: log_evaluation(rec, df.drop(columns="fit_s")))


def test_reading_a_missing_recording_is_a_named_error(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"nothing\.rrd"):
        read_recording(tmp_path / "nothing.rrd")


def test_read_recording_orders_rows_by_time_not_by_text(tmp_path: Path) -> None:
    import rerun as rr

    def build(rec):
        for case in (10, 2, 0):
            rec.set_time("case", sequence=case)
            rec.log("x", rr.Scalars(float(case)))

    rows = read_recording(save_recording(tmp_path / "o.rrd", build))
    assert [r.times["case"] for r in rows["/x"]] == [0, 2, 10]


def test_a_trial_whose_arrays_disagree_is_named(tmp_path: Path) -> None:
    record = make_record()
    broken = TrialRecord(**{**record.__dict__, "coverage": record.coverage[:-2]})
    with pytest.raises(DataError, match="pick/0: coverage has 6 values for 8 time steps"):
        save_recording(tmp_path / "x.rrd", lambda rec: log_trial(rec, broken))


def test_active_rounds_show_each_rounds_teams_and_the_implied_region_growing(tmp_path: Path) -> None:
    from capreq.viz import log_active_rounds, rounds_tab

    model = CapabilityModel(("scout",), ("P",), ("look",), [[1.0]], [[2.0]])
    rounds = pd.DataFrame(
        {
            "round": [0, 0, 1, 0, 1],
            "task": ["look"] * 5,
            "team_id": ["1", "3", "2", "0", "4"],
            "scout": [1, 3, 2, 0, 4],
            "valid": [False, True, True, False, True],
            "label": ["told", "told", "told", "implied", "implied"],
        }
    )
    plots: list = []

    def build(rec):
        plots.extend(log_active_rounds(rec, model, rounds))
        return rounds_tab(plots)

    rows = read_recording(save_recording(tmp_path / "rounds.rrd", build))
    plane = "/active/teams/look/plane"
    told = timed(rows, f"{plane}/told", "Points2D:positions")
    implied = timed(rows, f"{plane}/implied", "Points2D:positions")
    asked = timed(rows, f"{plane}/asked", "Points2D:labels")
    assert [len(p) for p in told] == [2, 3] and [len(p) for p in implied] == [1, 2]
    assert [sorted(a) for a in asked] == [["1", "3"], ["2"]]
    counts = timed(rows, "/active/teams/look/counts/implied", "Scalars:scalars")
    assert [float(np.ravel(c)[0]) for c in counts] == [1.0, 2.0]
    assert "| 1 | 1 | 1 | 1 |" in rows["/active/summary"][0].values["TextDocument:text"][0]
    with pytest.raises(DataError, match="label"):
        log_active_rounds(None, model, rounds.drop(columns="label"))

"""Level features: the learner, the model file, the shaped truth and planning with a level model."""

from __future__ import annotations

import numpy as np
import pytest

from capreq.allocate import AllocationProblem, check_plan, solve_allocation
from capreq.config import example_config
from capreq.errors import DataError
from capreq.experiment import case_data, make_shaped_truth
from capreq.learn import CapabilityLearner, learn_from_labels
from capreq.learn._levels import LevelColumns
from capreq.model import CapabilityModel, level_capability, load_model


def _shaped(case: int, seed: int) -> tuple:
    gt, sub = np.random.SeedSequence([seed, case, 27]).spawn(2)
    truth = make_shaped_truth(case, np.random.default_rng(gt))
    return truth, truth.random_subset(200, np.random.default_rng(sub)), truth.dataset()


def _error(learner: CapabilityLearner, test: tuple) -> float:
    teams, tasks, valid = test
    return float(np.mean(learner.predict(teams, tasks) != valid))


def test_level_columns_reproduce_the_weights() -> None:
    """The difference columns and the level weights give the same totals for every count."""
    rng = np.random.default_rng(3)
    teams = rng.integers(0, 6, size=(50, 3))
    columns = LevelColumns.from_teams(teams)
    differences = rng.uniform(0, 1, size=(2, int(columns.n_levels.sum())))
    levels = columns.weights(differences)
    assert np.all(np.diff(levels, axis=2) <= 1e-12)  # non-increasing by construction
    beyond = np.vstack([teams, teams + 3])  # counts past the largest seen add the last weight
    np.testing.assert_allclose(columns.features(beyond) @ differences.T, level_capability(levels, beyond))


def test_levels_fit_a_diminishing_truth_the_counts_model_cannot() -> None:
    """Diminishing returns and one-is-enough: levels within 1 %, counts far off (a case of the bench)."""
    truth, train, test = _shaped(0, 0)
    fits = {
        features: CapabilityLearner(
            truth.capability_mask, truth.requirement_mask, use_negatives=True, features=features
        ).fit(*train)
        for features in ("counts", "levels")
    }
    assert _error(fits["levels"], test) <= 0.01
    assert _error(fits["counts"], test) > 0.03
    assert fits["levels"].negatives_accepted_ == 0
    assert np.all(np.diff(fits["levels"].levels_, axis=2) <= 1e-9)
    np.testing.assert_allclose(fits["levels"].capabilities_.sum(axis=1), 1.0)


def test_levels_stay_cumulative_on_a_cumulative_truth() -> None:
    """The difference penalty keeps equal weights when the labels say nothing else (paper LP)."""
    truth, trains = case_data(case=0, seed=0)
    counts = CapabilityLearner(truth.capability_mask, truth.requirement_mask).fit(*trains["random"])
    levels = CapabilityLearner(truth.capability_mask, truth.requirement_mask, features="levels")
    levels.fit(*trains["random"])
    teams, tasks, valid = trains["entire"]
    assert (
        np.mean(levels.predict(teams, tasks) != valid)
        <= np.mean(counts.predict(teams, tasks) != valid) + 1e-3
    )
    spread = levels.levels_.max(axis=2) - levels.levels_.min(axis=2)
    assert spread.max() < 1e-6


def test_ties_stay_cumulative() -> None:
    """Labels that allow any shape (valid teams only) get equal weights: the penalty breaks the tie."""
    mask = np.ones((1, 2), bool)
    teams = np.array([[1, 0], [0, 1], [3, 0]])
    valid = np.array([True, True, True])
    pinned = CapabilityLearner(mask, np.ones((1, 1), bool), features="levels", alpha_a=0.0)
    pinned.fit(teams, np.zeros(3, int), valid)
    assert np.ptp(pinned.levels_[0, 0]) < 1e-9


def test_one_is_enough_is_learned_from_negatives() -> None:
    """One capability, two tasks no cumulative row can both separate; a relay counted once can.

    Task 0: one relay and one radio do, four relays alone do not (a_radio > 3 a_relay for counts);
    task 1: one relay does, two radios do not (a_relay > 2 a_radio). Levels: w_relay = (1, 0, ...).
    """
    mask = np.ones((1, 2), bool)
    teams = np.array([[1, 1], [4, 0], [1, 0], [0, 2]])
    tasks = np.array([0, 0, 1, 1])
    valid = np.array([True, False, True, False])
    fits = {
        features: CapabilityLearner(mask, np.ones((1, 2), bool), use_negatives=True, features=features).fit(
            teams, tasks, valid
        )
        for features in ("counts", "levels")
    }
    assert fits["counts"].negatives_accepted_ >= 1
    assert fits["levels"].negatives_accepted_ == 0
    relay = fits["levels"].levels_[0, 0]
    assert relay[1:].max() < 0.25 * relay[0]  # the second relay adds (almost) nothing


def test_increasing_returns_are_counted_not_hidden() -> None:
    """The assumption: each further agent adds no more than the one before. Here a second agent of
    either type is what counts (two of a kind carry each task, one of each does not): with one
    capability no non-increasing weights cut both invalid teams, and the fit says so."""
    mask = np.ones((1, 2), bool)
    teams = np.array([[2, 0], [1, 1], [0, 2], [1, 1]])
    tasks = np.array([0, 0, 1, 1])
    valid = np.array([True, False, True, False])
    learner = CapabilityLearner(mask, np.ones((1, 2), bool), use_negatives=True, features="levels")
    assert learner.fit(teams, tasks, valid).negatives_accepted_ >= 1
    # increasing weights (0, 1) for both types would cut both: the shape constraint is what fails
    increasing = np.array([[[0.0, 1.0], [0.0, 1.0]]])
    assert (level_capability(increasing, teams[[1, 3]]) < 1.0).all()
    assert (level_capability(increasing, teams[[0, 2]]) >= 1.0).all()


def test_levels_with_an_inferred_pattern() -> None:
    truth, train, test = _shaped(1, 0)
    full = (np.ones((10, 6), bool), np.ones((10, truth.b.shape[1]), bool))
    learner = CapabilityLearner(*full, infer_pattern=True, use_negatives=True, features="levels").fit(*train)
    assert learner.levels_.shape[:2] == learner.capabilities_.shape
    assert _error(learner, test) < 0.03


def test_level_options_are_checked() -> None:
    mask = np.ones((1, 1), bool)
    with pytest.raises(DataError, match="features"):
        CapabilityLearner(mask, mask, features="curves").fit(np.ones((1, 1)), [0], [True])
    with pytest.raises(DataError, match="highs"):
        CapabilityLearner(mask, mask, features="levels", backend="cvxpy").fit(np.ones((1, 1)), [0], [True])


def test_level_model_round_trips_and_predicts(tmp_path) -> None:
    truth, train, test = _shaped(0, 1)
    learner = CapabilityLearner(
        truth.capability_mask, truth.requirement_mask, use_negatives=True, features="levels"
    )
    learner.fit(*train)
    names = [f"c{c}" for c in range(truth.A.shape[0])]
    model = learner.to_model([f"k{k}" for k in range(6)], names, [f"t{i}" for i in range(truth.b.shape[1])])
    assert model.features == "levels" and model.meta["features"] == "levels"
    model.to_json(tmp_path / "model.json")
    back = load_model(tmp_path)
    assert back == model and back.to_dict()["features"] == "levels"
    teams, tasks, _ = test
    np.testing.assert_array_equal(back.predict(teams, tasks), learner.predict(teams, tasks))
    counts = CapabilityModel.from_dict(
        {k: v for k, v in model.to_dict().items() if k not in ("features", "levels")}
    )
    assert counts.features == "counts" and counts.levels is None


_GOOD = b'"agent_types": ["a"], "capabilities": ["P"], "tasks": ["t"], "A": [[1]], "b": [[1]]'


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "empty"),
        (b'{"agent_types": [', "not valid JSON"),
        (bytes(range(256)), "not a text file"),
        (b"[1, 2]", "expected a JSON object"),
        (b'{"agent_types": "a", "capabilities": [], "tasks": [], "A": [], "b": []}', "'agent_types'"),
        (b"{" + _GOOD.replace(b'[[1]], "b"', b'[["x"]], "b"') + b"}", "'A'"),
        (b"{" + _GOOD + b', "meta": 3}', "'meta'"),
        (b"{" + _GOOD + b', "features": "levels"}', "'levels'"),
        (b"{" + _GOOD + b', "features": "curves"}', "'features'"),
        (b"{" + _GOOD + b', "tol": [1]}', "'tol'"),
    ],
)
def test_a_broken_model_file_names_the_file_and_field(tmp_path, content: bytes, message: str) -> None:
    path = tmp_path / "model.json"
    path.write_bytes(content)
    with pytest.raises(DataError, match=message) as caught:
        load_model(tmp_path)
    assert str(path) in str(caught.value)


def _one_task(levels: np.ndarray | None) -> AllocationProblem:
    legs = np.array([[[0.0, 10.0, 10.0], [10.0, 0.0, 0.0], [10.0, 0.0, 0.0]]])
    weights = np.array([[[1.0, 0.3, 0.3, 0.3], [0.6, 0.6, 0.6, 0.6]]])
    return AllocationProblem(
        weights[:, :, 0],
        [[1.35]],
        [4, 4],
        np.concatenate([legs, legs]),
        [[5.0], [5.0]],
        np.concatenate([legs, 5 * legs]),  # the second type costs more energy
        [1000.0, 1000.0],
        levels=weights if levels is None else levels,
    )


@pytest.mark.parametrize("formulation", ["arc", "paper", "strong"])
def test_planning_with_a_level_model(formulation: str) -> None:
    """Two of the first type reach 1.3 < 1.35 under levels: the plan takes three; the checker agrees."""
    problem = _one_task(None)
    result = solve_allocation(problem, formulation=formulation, time_limit_s=20)
    assert result.has_plan and check_plan(problem, result) == []
    assert problem.team_valid(result.teams[:, 0], 0)
    counts = solve_allocation(
        AllocationProblem(**{**vars(problem), "levels": None}), formulation=formulation, time_limit_s=20
    )
    assert counts.teams[:, 0].tolist() == [2, 0]
    assert check_plan(problem, counts) == ["task task0: capability0 1.3 < required 1.35"]


def test_problem_refuses_increasing_levels() -> None:
    with pytest.raises(DataError, match="non-increasing"):
        _one_task(np.array([[[1.0, 2.0], [0.6, 0.6]]]))


def test_stage_learns_levels_and_keeps_the_cache_key() -> None:
    config = example_config()
    before = config.section_dump("learning")
    assert (
        example_config()
        .model_copy(update={"learning": config.learning.model_copy(update={"features": "counts"})})
        .section_dump("learning")
        == before
    )
    import pandas as pd

    labels = pd.DataFrame(
        {
            "task": ["look"] * 4 + ["fetch"] * 2,
            "scout": [1, 3, 0, 2, 0, 0],
            "lifter": [1, 0, 2, 0, 1, 2],
            "valid": [True, False, True, False, False, True],
        }
    )
    levels = config.model_copy(
        update={"learning": config.learning.model_copy(update={"features": "levels", "use_negatives": True})}
    )
    model, report = learn_from_labels(labels, levels)
    assert model.features == "levels" and report["features"] == "levels"
    assert report["training_error"] == 0.0
    assert report["pattern"]["given"]["capability_mask"]["P"] == ["scout", "lifter"]


def test_stage_infers_the_pattern_and_reports_both() -> None:
    """learning.infer_pattern: the stage searches the pattern; report and model carry given and learned."""
    import pandas as pd

    config = example_config()
    labels = pd.DataFrame(
        {
            "task": ["look"] * 4 + ["fetch"] * 3,
            "scout": [1, 0, 2, 0, 0, 0, 1],
            "lifter": [0, 1, 0, 0, 1, 2, 0],
            "valid": [True, True, True, False, False, True, False],
        }
    )
    learning = config.learning.model_copy(update={"infer_pattern": True, "use_negatives": True})
    inferred = config.model_copy(update={"learning": learning})
    assert inferred.section_dump("learning")["learning"]["infer_pattern"] is True
    model, report = learn_from_labels(labels, inferred)
    assert report["training_error"] == 0.0 and report["infer_pattern"] is True
    assert set(report["pattern"]) == {"given", "learned"}
    assert (
        model.meta["pattern"]["learned"]["capability_mask"] == report["pattern"]["learned"]["capability_mask"]
    )
    assert list(report["pattern"]["learned"]["capability_mask"]) == list(model.capabilities)


def test_bootstrap_with_levels_is_refused_when_the_config_is_read() -> None:
    from capreq.config import parse_config
    from capreq.errors import ConfigError

    raw = example_config().model_dump(mode="json")
    raw["learning"].update(features="levels", bootstrap=5)
    with pytest.raises(ConfigError, match=r"learning\.bootstrap"):
        parse_config(raw)


def test_the_bootstrap_refuses_level_features() -> None:
    """Its acceptance frequencies are A @ y >= b: a level model's would be wrong, so it says so."""
    from capreq.learn import ModelBootstrap

    mask = np.ones((1, 1), bool)
    boot = ModelBootstrap(mask, mask, n_boot=2, learner_options={"features": "levels"})
    with pytest.raises(DataError, match="features='levels'"):
        boot.fit(np.array([[1], [2]]), np.array([0, 0]), np.array([False, True]))


def test_levels_report_a_task_without_a_valid_team() -> None:
    """on_degenerate='report' works on level columns as on counts: that task is never met."""
    mask = np.ones((1, 2), bool)
    teams = np.array([[1, 0], [2, 1], [1, 1]])
    tasks = np.array([0, 0, 1])
    valid = np.array([False, True, False])
    for use_negatives in (False, True):
        learner = CapabilityLearner(
            mask,
            np.ones((1, 2), bool),
            features="levels",
            on_degenerate="report",
            use_negatives=use_negatives,
        ).fit(teams, tasks, valid)
        assert np.isinf(learner.requirements_[0, 1])
        assert learner.predict(np.array([[5, 5]]), np.array([1])).tolist() == [False]


def test_build_problem_carries_the_level_model() -> None:
    """The allocate stage's problem tests teams exactly as the model predicts them."""
    from capreq.allocate import build_problem

    config = example_config(allocation={"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}})
    levels = np.array([[[0.5, 0.1, 0.0], [0.5, 0.5, 0.5]], [[0.0, 0.0, 0.0], [1.0, 0.2, 0.2]]])
    model = CapabilityModel(
        ("scout", "lifter"),
        ("P", "ML"),
        ("look", "fetch"),
        levels[:, :, 0],
        [[0.6, 0.0], [0.0, 1.1]],
        levels=levels,
    )
    problem, _ = build_problem(config, model)
    assert problem.levels is not None
    grid = np.array([[a, b] for a in range(4) for b in range(4)])
    for task in (0, 1):
        expected = model.predict(grid, [task] * len(grid))
        assert problem.meets(grid, task).tolist() == expected.tolist()
        capped = expected & (grid.sum(axis=1) <= (problem.max_team_size or np.inf))  # team_valid caps size
        assert [problem.team_valid(team, task) for team in grid] == capped.tolist()


def test_a_large_level_penalty_forces_equal_weights_and_counts_what_it_costs() -> None:
    """The assumption: the difference penalty only breaks ties. Made dearer than a cut, it wins."""
    mask = np.ones((1, 2), bool)
    teams = np.array([[1, 1], [4, 0], [1, 0], [0, 2]])  # the one-is-enough example above
    tasks = np.array([0, 0, 1, 1])
    valid = np.array([True, False, True, False])
    dear = CapabilityLearner(
        mask, np.ones((1, 2), bool), use_negatives=True, features="levels", level_penalty=100.0
    ).fit(teams, tasks, valid)
    assert np.ptp(dear.levels_[0], axis=1).max() < 1e-9  # cumulative against the data
    assert dear.negatives_accepted_ >= 1  # and the invalid team it cannot cut is counted


def test_types_that_work_in_pairs_are_counted_not_hidden() -> None:
    """The assumption: a team's total is a sum over types. Pairs (0, 1) and (2, 3) carry the task, the
    crossed pairs do not: g0 + g1 >= b and g2 + g3 >= b sum to what g0 + g2 < b and g1 + g3 < b forbid,
    so with one capability some invalid team stays accepted, and the fit counts it."""
    teams = np.array([[1, 1, 0, 0], [0, 0, 1, 1], [1, 0, 1, 0], [0, 1, 0, 1]])
    valid = np.array([True, True, False, False])
    learner = CapabilityLearner(
        np.ones((1, 4), bool), np.ones((1, 1), bool), use_negatives=True, features="levels"
    )
    assert learner.fit(teams, np.zeros(4, int), valid).negatives_accepted_ >= 1
    assert np.array_equal(learner.predict(teams[:2], np.zeros(2, int)), [True, True])  # valid stay valid

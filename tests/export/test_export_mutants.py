"""Known answers the mutation run found missing in the exports: fleets, STRATA's arrays, capreq's JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from capreq.config import example_config
from capreq.errors import DataError
from capreq.export import (
    PlannerProblem,
    check_entries,
    export_problem,
    fleet_from_config,
    fleet_from_plan,
    model_features,
    read_capreq,
    read_export,
    read_itags,
    read_lp,
    read_strata,
    write_capreq,
    write_itags,
    write_lp,
    write_strata,
)
from capreq.export._lp import _dense
from capreq.model import DEFAULT_TOL, CapabilityModel

PLACES = {"task_locations": {"look": [15.0, 10.0], "fetch": [15.0, 20.0]}}


def demo_model(tol: float = 1e-3) -> CapabilityModel:
    """The example config's types, capabilities and tasks."""
    return CapabilityModel(
        ("scout", "lifter"),
        ("P", "ML"),
        ("look", "fetch"),
        np.array([[1.0, 0.5], [0.0, 1.0]]),
        np.array([[1.0, 0.0], [0.0, 2.0]]),
        tol,
    )


def test_the_fleet_of_a_config_in_the_models_type_order() -> None:
    config = example_config(allocation={**PLACES, "fleet": {"scout": 3, "lifter": 1}})
    assert fleet_from_config(config, demo_model()) == (3, 1)
    assert fleet_from_config(example_config(allocation={**PLACES, "fleet": 2}), demo_model()) == (2, 2)


def test_a_config_without_a_fleet_or_with_other_types_is_named() -> None:
    with pytest.raises(DataError, match=r"^config 'demo': no `allocation:` section, so no fleet$"):
        fleet_from_config(example_config(), demo_model())
    other = CapabilityModel(("lifter", "scout"), ("P",), ("look", "fetch"), np.ones((1, 2)), np.ones((1, 2)))
    message = r"^config agent types \['scout', 'lifter'\] differ from the model's \['lifter', 'scout'\]$"
    with pytest.raises(DataError, match=message):
        fleet_from_config(example_config(allocation=PLACES), other)


def test_strata_keeps_the_tolerance_and_defaults_it(tmp_path: Path) -> None:
    path = write_strata(PlannerProblem(demo_model(1e-3), (2, 1)), tmp_path / "p.npz")
    back = read_strata(path)
    assert back.model.tol == 1e-3 and back.fleet == (2, 1)
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files if name != "tol"}
    np.savez(tmp_path / "no_tol.npz", **arrays)
    assert read_strata(tmp_path / "no_tol.npz").model.tol == DEFAULT_TOL


def test_strata_refusals_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"missing\.npz: file not found$"):
        read_strata(tmp_path / "missing.npz")
    path = write_strata(PlannerProblem(demo_model()), tmp_path / "p.npz")
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files if name != "tasks"}
    np.savez(tmp_path / "no_tasks.npz", **arrays)
    with pytest.raises(DataError, match=r"no_tasks\.npz: missing array\(s\) \['tasks'\]$"):
        read_strata(tmp_path / "no_tasks.npz")
    np.savez(tmp_path / "half.npz", **arrays, tasks=np.array(["look", "fetch"]), fleet=np.array([1.5, 1.0]))
    with pytest.raises(DataError, match=r"half\.npz: fleet counts must be whole numbers"):
        read_strata(tmp_path / "half.npz")


def capreq_doc(tmp_path: Path, **changes: object) -> Path:
    """capreq's JSON of the demo model with a fleet, some fields changed (None: removed)."""
    path = write_capreq(PlannerProblem(demo_model(), (2, 1)), tmp_path / "m.json")
    doc = json.loads(path.read_text())
    for key, value in changes.items():
        if value is None:
            doc.pop(key)
        else:
            doc[key] = value
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"features": "bins"}, r"m\.json: features 'bins': a capreq model's features are one of"),
        (
            {"fleet": {"scout": 2}},
            r"m\.json: `fleet` must map every agent type \['scout', 'lifter'\] to a count$",
        ),
        ({"fleet": [2, 1]}, r"m\.json: `fleet` must map every agent type"),
        ({"fleet": {"scout": 1.5, "lifter": 1}}, r"m\.json: fleet counts must be whole numbers"),
    ],
)
def test_capreq_json_refusals_name_the_file(tmp_path: Path, changes: dict, match: str) -> None:
    with pytest.raises(DataError, match=match):
        read_capreq(capreq_doc(tmp_path, **changes))


def test_a_broken_model_in_capreq_json_names_the_file(tmp_path: Path) -> None:
    path = capreq_doc(tmp_path)
    doc = json.loads(path.read_text())
    doc["A"] = [[1.0]]  # not the (capabilities x agent types) shape
    path.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"^\S*m\.json: "):
        read_capreq(path)
    assert read_capreq(capreq_doc(tmp_path)).fleet == (2, 1)


def test_capreq_json_is_indented_says_its_format_and_writes_numpy_numbers(tmp_path: Path) -> None:
    model = CapabilityModel(
        ("scout", "lifter"),
        ("P",),
        ("look", "fetch"),
        np.array([[1.0, 1.0]]),
        np.array([[1.0, 2.0]]),
        meta={"gap": np.float32(0.25)},
    )
    path = write_capreq(PlannerProblem(model, (2, 1)), tmp_path / "m.json")
    assert path.read_text().startswith('{\n  "format": "capreq-model",\n  "agent_types": [\n    "scout"')
    doc = json.loads(path.read_text())
    assert doc["meta"] == {"gap": 0.25} and doc["fleet"] == {"scout": 2, "lifter": 1}


def write_report(tmp_path: Path, doc: object) -> Path:
    """An allocation_report.json holding `doc`."""
    path = tmp_path / "allocation_report.json"
    path.write_text(json.dumps(doc))
    return path


def test_the_fleet_of_a_plan_counts_each_route_by_its_type(tmp_path: Path) -> None:
    routes = [[0, ["depot", "look"]], [1, ["depot", "fetch"]], [0, ["depot"]]]
    assert fleet_from_plan(write_report(tmp_path, {"routes": routes}), demo_model()) == (2, 1)


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ([[0, []]], r"allocation_report\.json: not an allocation report \(no `routes` list\)$"),
        ({"routes": {"0": []}}, r"allocation_report\.json: not an allocation report"),
        (
            {"routes": [[0, []], ["x", []]]},
            r"allocation_report\.json: routes\[1\] is not \[agent_type, path\]$",
        ),
        ({"routes": [[2, []]]}, r"allocation_report\.json: routes\[0\] uses agent type 2; the model has 2$"),
        ({"routes": [[-1, []]]}, r"routes\[0\] uses agent type -1; the model has 2$"),
    ],
)
def test_a_plan_that_is_no_allocation_report_is_named(tmp_path: Path, doc: object, match: str) -> None:
    with pytest.raises(DataError, match=match):
        fleet_from_plan(write_report(tmp_path, doc), demo_model())


def itags_doc(tmp_path: Path, fleet: tuple[int, ...] | None = (2, 1), **changes: object) -> Path:
    """The ITAGS export of the demo model (tolerance 1e-3), some fields changed (None: removed)."""
    path = write_itags(PlannerProblem(demo_model(1e-3), fleet), tmp_path / "p.json")
    doc = json.loads(path.read_text())
    for key, value in changes.items():
        if value is None:
            doc.pop(key)
        else:
            doc[key] = value
    path.write_text(json.dumps(doc))
    return path


def test_itags_says_its_format_and_keeps_the_tolerance(tmp_path: Path) -> None:
    path = itags_doc(tmp_path)
    assert json.loads(path.read_text())["format"] == "itags-traits"
    back = read_itags(path)
    assert back.model.tol == 1e-3 and back.fleet == (2, 1)
    assert read_itags(itags_doc(tmp_path, tolerance=None)).model.tol == DEFAULT_TOL


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        (
            {"species": [{"name": "scout", "traits": ["x", 0]}, {"name": "lifter", "traits": [0.5, 1]}]},
            r"p\.json: traits must be one number per trait",
        ),
        (
            {
                "species": [
                    {"name": "scout", "traits": [1, 0], "count": 2},
                    {"name": "lifter", "traits": [0.5, 1]},
                ]
            },
            r"p\.json: some species have a `count` and some do not$",
        ),
        (
            {
                "species": [
                    {"name": "scout", "traits": [1, 0], "count": 1.5},
                    {"name": "lifter", "traits": [0.5, 1], "count": 1},
                ]
            },
            r"p\.json: fleet counts must be whole numbers",
        ),
    ],
)
def test_itags_refusals_name_the_file(tmp_path: Path, changes: dict, match: str) -> None:
    with pytest.raises(DataError, match=match):
        read_itags(itags_doc(tmp_path, **changes))


@pytest.mark.parametrize("position", [0, 1])
def test_itags_refuses_a_null_trait_naming_the_species_and_trait(tmp_path: Path, position: int) -> None:
    traits = [1, 0]
    traits[position] = None
    species = [{"name": "scout", "traits": traits}, {"name": "lifter", "traits": [0.5, 1]}]
    trait = json.loads(itags_doc(tmp_path).read_text())["traits"][position]
    with pytest.raises(
        DataError, match=rf"p\.json: species 'scout' has no finite value for trait '{trait}'$"
    ):
        read_itags(itags_doc(tmp_path, fleet=None, species=species))


def test_itags_refuses_a_null_desired_trait_naming_the_task(tmp_path: Path) -> None:
    doc = json.loads(itags_doc(tmp_path).read_text())
    tasks = doc["tasks"]
    tasks[1]["desired_traits"][0] = None
    name, trait = tasks[1]["name"], doc["traits"][0]
    with pytest.raises(DataError, match=rf"p\.json: task '{name}' has no finite value for trait '{trait}'$"):
        read_itags(itags_doc(tmp_path, tasks=tasks))


def lp_file(tmp_path: Path, rows: list[str], columns: list[str]) -> Path:
    """A hand-written CPLEX LP file: the rows (``name: expression >= rhs``) over integer columns."""
    lines = ["Minimize", " obj: " + " + ".join(columns), "Subject To", *[f" {row}" for row in rows]]
    lines += ["Bounds", *[f" 0 <= {c} <= 3" for c in columns], "General", " " + " ".join(columns), "End"]
    text = "\n".join(lines) + "\n"
    path = tmp_path / "p.lp"
    path.write_text(text)
    return path


def test_a_hand_written_lp_block_reads_back(tmp_path: Path) -> None:
    rows = [
        "P.look: y.scout.look + 0.5 y.lifter.look >= 1",
        "P.fetch: y.scout.fetch + 0.5 y.lifter.fetch >= 2",
    ]
    back = read_lp(
        lp_file(tmp_path, rows, ["y.scout.look", "y.lifter.look", "y.scout.fetch", "y.lifter.fetch"])
    )
    assert back.model.agent_types == ("scout", "lifter") and back.model.tasks == ("look", "fetch")
    assert (
        back.model.A.tolist() == [[1.0, 0.5]]
        and back.model.b.tolist() == [[1.0, 2.0]]
        and back.fleet == (3, 3)
    )


@pytest.mark.parametrize(
    ("rows", "columns", "match"),
    [
        (
            ["P.look: x + y.lifter.look >= 1"],
            ["x", "y.lifter.look"],
            r"p\.lp: column 'x' is not a capreq export name$",
        ),
        (["P: y.scout.look >= 1"], ["y.scout.look"], r"p\.lp: row 'P' is not a capreq export name$"),
        (
            ["P.look: z.scout.look >= 1"],
            ["z.scout.look"],
            r"p\.lp: columns must be named y\.<agent type>\.<task>$",
        ),
        (
            ["P.look: y.scout.look >= 1", "P.fetch: y.scout.look >= 1"],
            ["y.scout.look"],
            r"p\.lp: row P\.fetch names a task with no columns$",
        ),
        (
            ["P.look: y.scout.look + y.lifter.look >= 1", "P.fetch: y.scout.fetch >= 1"],
            ["y.scout.look", "y.lifter.look", "y.scout.fetch"],
            r"p\.lp: no column y\.lifter\.fetch$",
        ),
        (
            ["P.look: y.scout.look >= 1", "P.fetch: 2 y.scout.fetch >= 1"],
            ["y.scout.look", "y.scout.fetch"],
            r"p\.lp: row P\.fetch gives scout 2 of P, another task's row 1$",
        ),
    ],
)
def test_an_lp_that_is_no_capreq_block_is_named(
    tmp_path: Path, rows: list[str], columns: list[str], match: str
) -> None:
    with pytest.raises(DataError, match=match):
        read_lp(lp_file(tmp_path, rows, columns))


def test_an_lp_file_missing_or_unreadable_is_named(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"none\.lp: file not found$"):
        read_lp(tmp_path / "none.lp")
    (tmp_path / "bad.lp").write_bytes(b"garbage ::: \x00\x01 not an lp\n")
    with pytest.raises(DataError, match=r"bad\.lp: HiGHS cannot read it as an LP or MPS model$"):
        read_lp(tmp_path / "bad.lp")


def test_a_row_wise_matrix_is_made_dense() -> None:
    import highspy  # the LP export's own dependency, as in capreq.export._lp

    highs = highspy.Highs()
    highs.setOptionValue("output_flag", False)
    highs.addVars(3, np.zeros(3), np.ones(3))
    highs.addRow(1.0, highspy.kHighsInf, 2, np.array([0, 2], dtype=np.int32), np.array([2.0, 3.0]))
    highs.addRow(1.0, highspy.kHighsInf, 1, np.array([1], dtype=np.int32), np.array([4.0]))
    lp = highs.getLp()
    assert lp.a_matrix_.format_ == highspy.MatrixFormat.kRowwise  # the branch under test
    assert _dense(lp, 2, 3).tolist() == [[2.0, 0.0, 3.0], [0.0, 4.0, 0.0]]


def test_the_lp_export_prints_nothing(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    for name in ("p.lp", "p.mps"):
        read_lp(write_lp(PlannerProblem(demo_model(), (2, 1)), tmp_path / name))
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")  # HiGHS, left talking, says "Writing the model to ..."


@pytest.mark.parametrize(("name", "said"), [("p", "'no suffix'"), ("p.txt", "'.txt'")])
def test_an_lp_export_path_needs_its_suffix(tmp_path: Path, name: str, said: str) -> None:
    with pytest.raises(DataError, match=rf"an LP export is written as \.lp or \.mps, not {said}$"):
        write_lp(PlannerProblem(demo_model()), tmp_path / name)


def test_an_unknown_format_lists_the_formats(tmp_path: Path) -> None:
    message = r"^unknown export format 'csv'; choose from \['itags', 'strata', 'lp', 'json'\]$"
    with pytest.raises(DataError, match=message):
        export_problem(PlannerProblem(demo_model()), tmp_path / "p.csv", "csv")
    with pytest.raises(DataError, match=message):
        read_export(tmp_path / "p.csv", "csv")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", r"p\.json: not valid JSON \("),
        ("[1, 2]", r"p\.json: expected a JSON object at the top level$"),
    ],
)
def test_a_file_that_is_no_json_object_is_named(tmp_path: Path, text: str, match: str) -> None:
    (tmp_path / "p.json").write_text(text)
    with pytest.raises(DataError, match=match):
        read_itags(tmp_path / "p.json")


@pytest.mark.parametrize(
    ("counts", "match"),
    [
        (["x", 1], r"p\.json: fleet counts must be whole numbers, got \['x', 1\]$"),
        ([-1, 1], r"p\.json: fleet counts must be >= 0, got \(-1, 1\)$"),
    ],
)
def test_a_fleet_count_that_is_no_count_is_named(tmp_path: Path, counts: list, match: str) -> None:
    species = [{"name": "scout", "traits": [1, 0], "count": counts[0]}]
    species.append({"name": "lifter", "traits": [0.5, 1], "count": counts[1]})
    with pytest.raises(DataError, match=match):
        read_itags(itags_doc(tmp_path, species=species))


def test_a_given_fleet_is_kept_as_a_tuple_of_ints() -> None:
    problem = PlannerProblem(demo_model(), [np.int64(2), 1.0])  # type: ignore[arg-type]  # as a file gives it
    assert problem.fleet == (2, 1) and all(type(n) is int for n in problem.fleet)


def test_the_features_of_a_model_json() -> None:
    assert model_features({}, "m.json") == "counts"
    assert model_features({"features": "levels"}, "m.json") == "levels"


def test_every_json_export_is_indented(tmp_path: Path) -> None:
    path = write_itags(PlannerProblem(demo_model()), tmp_path / "p.json")
    assert path.read_text().startswith('{\n  "format": "itags-traits",\n  "traits": [\n    "P"')


def test_each_lp_format_is_written_as_its_suffix_says(tmp_path: Path) -> None:
    problem = PlannerProblem(demo_model(), (2, 1))
    assert write_lp(problem, tmp_path / "p.lp").read_text().startswith("\\ File written by HiGHS .lp file")
    assert write_lp(problem, tmp_path / "p.mps").read_text().startswith("NAME")


@pytest.mark.parametrize(
    ("names", "match"),
    [
        (
            {"capabilities": ("P x", "ML")},
            r"^capability 'P x': an LP/MPS export needs names of letters, digits",
        ),
        ({"tasks": ("look", "fe-tch")}, r"^task 'fe-tch': .* \(use the itags, strata or json format\)$"),
    ],
)
def test_an_lp_name_that_is_no_identifier_is_named(tmp_path: Path, names: dict, match: str) -> None:
    fields = {"capabilities": ("P", "ML"), "tasks": ("look", "fetch"), **names}
    model = CapabilityModel(
        ("scout", "lifter"), fields["capabilities"], fields["tasks"], np.eye(2), np.eye(2)
    )
    with pytest.raises(DataError, match=match):
        write_lp(PlannerProblem(model), tmp_path / "p.lp")


@pytest.mark.parametrize(
    ("matrix", "value", "match"),
    [
        (
            "A",
            np.nan,
            r"^A\[P, scout\] = nan: not a finite capability \(capability 'P' of agent type 'scout'\)$",
        ),
        (
            "A",
            np.inf,
            r"^A\[P, scout\] = inf: not a finite capability \(capability 'P' of agent type 'scout'\)$",
        ),
        ("b", np.nan, r"^b\[P, look\] = nan: not a finite requirement \(capability 'P' of task 'look'\)$"),
    ],
)
def test_each_entry_no_planner_can_use_is_named(matrix: str, value: float, match: str) -> None:
    A, b = np.array([[1.0, 0.5], [0.0, 1.0]]), np.array([[1.0, 0.0], [0.0, 2.0]])
    (A if matrix == "A" else b)[0, 0] = value
    with pytest.raises(DataError, match=match):
        check_entries(CapabilityModel(("scout", "lifter"), ("P", "ML"), ("look", "fetch"), A, b))

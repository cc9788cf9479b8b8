"""Fuzzed trial tables and configs: every outcome is the table or config, or one named CapreqError.

Hypothesis draws tables (columns, cell types and ranges, encodings, CSV/TSV/Parquet) for
`capreq import-trials` and `import_trials`, and config files (a field replaced by a value of another
type or range, bytes, encodings) for `load_config`. Nothing may raise another exception, and a
refused import leaves the experiment folder byte for byte as it was.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pandas as pd
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from capreq.cli import app
from capreq.config import load_config, parse_config
from capreq.errors import CapreqError
from capreq.trials import import_trials
from tests.helpers import raw_config

CONFIG = parse_config(raw_config())
TEAMS = {"explore": ["1-0", "0-1", "2-0", "1-1"], "pick_light": ["0-1", "0-2"]}
# the library's import is cheap, a command costs ~0.1 s: together about 20 s at idle
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FUZZ_COMMAND = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])

CELLS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(["", " ", "nan", "NA", "1e20", "-1", "2.5", "true", "no", "0-1", "1,1", "explore", "x"]),
)


@st.composite
def tables(draw: st.DrawFn) -> pd.DataFrame:
    """A table of trials: mostly well-formed rows, then some cells and columns broken."""
    n = draw(st.integers(min_value=0, max_value=6))
    rows = []
    for trial in range(n):
        task = draw(st.sampled_from(sorted(TEAMS)))
        done = draw(st.booleans())
        rows.append(
            {
                "task": task,
                "team": draw(st.sampled_from(TEAMS[task])),
                "trial": trial,
                "completion_s": draw(st.floats(min_value=0, max_value=500)) if done else "",
                "completed": done,
                "failure": "" if done else "battery low",
            }
        )
    table = pd.DataFrame(rows, columns=["task", "team", "trial", "completion_s", "completed", "failure"])
    table = table.astype(object)
    for _ in range(draw(st.integers(min_value=0, max_value=3))):
        column = draw(st.sampled_from([*table.columns, "scout", "lifter", "seed", "trace", "junk"]))
        if column not in table or draw(st.booleans()):
            table[column] = pd.Series([draw(CELLS) for _ in range(len(table))], dtype=object)
        elif len(table):
            table[column] = table[column].astype(object)
            table.at[draw(st.integers(min_value=0, max_value=len(table) - 1)), column] = draw(CELLS)
    if draw(st.integers(min_value=0, max_value=9)) == 0 and len(table.columns):
        table = table.drop(columns=draw(st.sampled_from(list(table.columns))))
    return table


def write_table(table: pd.DataFrame, folder: Path, form: str) -> Path:
    """The table as CSV (UTF-8, UTF-16 or Latin-1), TSV or Parquet (whatever types it holds)."""
    if form == "parquet":
        path = folder / "rig.parquet"
        try:
            table.to_parquet(path)
        except Exception:  # pyarrow cannot store a mixed column: the rig would write strings
            table.astype(str).to_parquet(path)
        return path
    suffix, sep, encoding = {
        "csv": (".csv", ",", "utf-8"),
        "tsv": (".tsv", "\t", "utf-8"),
        "utf16": (".csv", ",", "utf-16"),
        "latin1": (".csv", ",", "latin-1"),
    }[form]
    path = folder / f"rig{suffix}"
    path.write_bytes(table.to_csv(index=False, sep=sep).encode(encoding, errors="replace"))
    return path


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


FORMS = st.sampled_from(["csv", "tsv", "parquet", "utf16", "latin1"])


@FUZZ
@given(table=tables(), form=FORMS)
def test_a_fuzzed_table_imports_or_is_refused_by_name(table: pd.DataFrame, form: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = write_table(table, Path(tmp), form)
        try:
            trials = import_trials(path, CONFIG)
        except CapreqError as exc:
            assert str(exc).startswith(str(path)), exc
            return
        assert trials["completed"].dtype == bool and trials["trial"].dtype == "int64"
        assert (trials["completion_s"].notna() == trials["completed"]).all()  # no time silently dropped


@FUZZ_COMMAND
@given(table=tables(), form=FORMS)
def test_a_refused_import_leaves_the_experiment_folder_as_it_was(table: pd.DataFrame, form: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        config_path = folder / "tiny.yaml"
        config_path.write_text(yaml.safe_dump(raw_config(data_dir=str(folder / "data"))))
        exp_dir = folder / "data" / "tiny"
        exp_dir.mkdir(parents=True)
        (exp_dir / "trials.parquet").write_bytes(b"the trials imported before")
        before = snapshot(exp_dir)
        path = write_table(table, folder, form)
        run = CliRunner().invoke(app, ["import-trials", str(path), str(config_path), "--force"])
        assert run.exit_code in (0, 2), run.output
        assert run.exception is None or isinstance(run.exception, SystemExit), repr(run.exception)
        if run.exit_code == 2:
            assert run.output.startswith("error: ") and snapshot(exp_dir) == before, run.output


def replace_field(raw: dict, path: list, value: object) -> None:
    """Set raw[path[0]][path[1]]... = value, through dicts and lists."""
    node = raw
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


FIELDS = [
    ["experiment"],
    ["seed"],
    ["data_dir"],
    ["agent_types", 0, "speed_mps"],
    ["agent_types", 1, "pick_time_s"],
    ["tasks", 0, "threshold_s"],
    ["tasks", 1, "allowed_types"],
    ["sampling", "max_per_type"],
    ["sim", "trials"],
    ["sim", "dt_s"],
    ["sim", "time_cap_s"],
    ["sim", "workers"],
    ["learning", "capabilities"],
    ["learning", "capability_mask"],
    ["labeling"],
]
VALUES = st.one_of(
    CELLS,
    st.lists(st.text(max_size=4), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
    st.just({"min_probability": math.nan}),
)


@FUZZ
@given(
    edits=st.lists(st.tuples(st.sampled_from(FIELDS), VALUES), max_size=3),
    encoding=st.sampled_from(["utf-8", "utf-8-sig", "utf-16", "latin-1"]),
    garbage=st.one_of(st.just(b""), st.binary(max_size=12)),
)
def test_a_fuzzed_config_loads_or_is_refused_by_name(edits: list, encoding: str, garbage: bytes) -> None:
    raw = raw_config()
    for path, value in edits:
        replace_field(raw, path, value)
    try:
        text = yaml.safe_dump(raw, allow_unicode=True)
    except yaml.YAMLError:
        return
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "cfg.yaml"
        path.write_bytes(text.encode(encoding, errors="replace") + garbage)
        try:
            load_config(path)
        except CapreqError as exc:
            assert str(exc).startswith(str(path)) or str(exc).startswith("--set"), exc

"""Options that several commands share, so each means the same everywhere: `--set` and the config.

capreq.config loads no pandas, so these import it at the top: building the command line stays light.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import typer

from capreq.config import ExperimentConfig, load_config, parse_assignments

SET_OPTION = typer.Option(
    [],
    "--set",
    metavar="KEY=VALUE",
    help="Override a config field: key.path=value (a YAML value; repeatable).",
)


def load_with_overrides(config_path: Path, sets: Sequence[str] | None = ()) -> ExperimentConfig:
    """The config at `config_path` with `--set key.path=value` overrides applied and validated.

    Examples
    --------
    >>> config = load_with_overrides(Path("configs/paper_case_study.yaml"), ["seed=7", "sim.trials=3"])
    >>> config.seed, config.sim.trials
    (7, 3)
    """
    return load_config(config_path, parse_assignments(list(sets or ())))

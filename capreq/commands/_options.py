"""Options that several commands share, so each means the same everywhere: `--set`, the config, seeds.

capreq.config loads no pandas, so these import it at the top: building the command line stays light.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import typer

from capreq.config import ExperimentConfig, load_config, parse_assignments

SET_OPTION = typer.Option(
    [],
    "--set",
    metavar="KEY=VALUE",
    help="Override a config field: key.path=value (a YAML value; repeatable).",
)


def seed_option(default: int | None, help: str, *names: str) -> Any:
    """A `--seed`-like option (``names``, default ``--seed``): a whole number >= 0, as `seed:` in a config.

    numpy's generators take no negative seed, so -1 is a usage error (exit 2) before anything runs.
    """
    return typer.Option(default, *(names or ("--seed",)), min=0, help=help)


def load_with_overrides(
    config_path: Path, sets: Sequence[str] | None = (), options: Mapping[str, Any] | None = None
) -> ExperimentConfig:
    """The config at `config_path` with `--set key.path=value` overrides applied and validated.

    `options` are a command's own options as dotted overrides with typed values (e.g.
    ``{"sim.log_traces": False}`` for --no-logs); they are set after the --set ones, so an option
    given on the command line wins, and the config validates them as it validates --set.

    Examples
    --------
    >>> config = load_with_overrides(Path("configs/paper_case_study.yaml"), ["seed=7", "sim.trials=3"])
    >>> config.seed, config.sim.trials
    (7, 3)
    >>> load_with_overrides(Path("configs/paper_case_study.yaml"), ["seed=7"], {"seed": 8}).seed
    8
    """
    return load_config(config_path, {**parse_assignments(list(sets or ())), **(options or {})})

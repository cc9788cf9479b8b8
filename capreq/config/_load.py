"""Reading a config: YAML files with errors naming file and field, and dotted `--set` overrides."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from capreq.config._checks import check_sizes
from capreq.config._schema import ExperimentConfig
from capreq.errors import ConfigError


def load_config(path: str | Path, overrides: dict[str, Any] | None = None) -> ExperimentConfig:
    """Load and validate a YAML config; errors name the file and the field at fault.

    Parameters
    ----------
    path : str or Path
        The YAML file.
    overrides : dict, optional
        Dotted keys and values set before validation, e.g. ``{"sim.trials": 3}`` (the CLI's
        ``--set sim.trials=3``); missing sections are created.

    Returns
    -------
    ExperimentConfig
        The validated config.

    Raises
    ------
    ConfigError
        When the file is missing, is not YAML, its top level is not a mapping, an override walks
        into a value that is not a section, or a field is invalid (one line per field, naming the
        file and the field).

    Examples
    --------
    >>> import pathlib
    >>> import tempfile
    >>> text = '''
    ... experiment: demo
    ... agent_types:
    ...   - {name: scout, speed_mps: 1.0, perception_range_m: 1.5}
    ... tasks:
    ...   - {name: look, kind: explore, threshold_s: 60}
    ... learning:
    ...   capabilities: [P]
    ...   capability_mask: {P: [scout]}
    ...   requirement_mask: {look: [P]}
    ... '''
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "demo.yaml"
    ...     _ = path.write_text(text)
    ...     config = load_config(path, overrides={"sim.trials": 3})
    >>> config.experiment, config.agent_type_names, config.sim.trials
    ('demo', ['scout'], 3)
    >>> load_config("no/such/config.yaml")
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: no/such/config.yaml: config file not found
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: config file not found")
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    for dotted, value in (overrides or {}).items():
        _set_dotted(raw, dotted, value)
    return parse_config(raw, source=str(path))


def parse_config(raw: dict[str, Any], source: str = "<config>") -> ExperimentConfig:
    """Validate a config mapping, turning pydantic's report into a ConfigError naming the field.

    Parameters
    ----------
    raw : dict
        The config as plain data (what YAML gives).
    source : str, default "<config>"
        Where it came from, the start of every error line.

    Returns
    -------
    ExperimentConfig

    Raises
    ------
    ConfigError
        One line per invalid field: ``source: field.path: message``; or work too large to run
        (`check_sizes`: the field, the size and the limit).

    Examples
    --------
    >>> parse_config({"experiment": "demo"}, source="demo.yaml")
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: demo.yaml: agent_types: Field required
    demo.yaml: tasks: Field required
    demo.yaml: learning: Field required
    """
    try:
        config = ExperimentConfig.model_validate(raw)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            field = ".".join(str(p) for p in err["loc"])
            if not field or err["type"] == "value_error":
                # a cross-field check: its message starts with the field it names, relative to the
                # model that checks (the config: "learning.capability_mask[P]: ..."; a section,
                # whose field path comes first: "allocation." + "depot: ...")
                message = err["msg"].removeprefix("Value error, ")
                lines.append(f"{source}: {field + '.' if field else ''}{message}")
                continue
            lines.append(f"{source}: {field}: {err['msg']}")
        raise ConfigError("\n".join(lines)) from None
    check_sizes(config, source)  # before any stage enumerates a space or builds a to-do list
    return config


def _set_dotted(raw: dict[str, Any], dotted: str, value: Any) -> None:
    """Set raw['a']['b'] = value for dotted = 'a.b' (CLI --set overrides)."""
    *parents, leaf = dotted.split(".")
    node = raw
    for key in parents:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {dotted}: {key} is not a section")
    node[leaf] = value


def parse_assignments(pairs: Sequence[str]) -> dict[str, Any]:
    """CLI `--set key=value` pairs -> {dotted key: YAML-typed value}."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {pair!r}: expected key=value, e.g. learning.alpha_a=0.5")
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {pair!r}: value is not valid YAML: {exc}") from exc
    return out


def apply_overrides(config: ExperimentConfig, overrides: Mapping[str, Any] | None) -> ExperimentConfig:
    """A copy of `config` with dotted overrides set, validated again (errors name the field)."""
    if not overrides:
        return config
    raw = config.model_dump(mode="json")
    for dotted, value in overrides.items():
        *parents, leaf = dotted.split(".")
        node = raw
        for key in parents:
            if node.get(key) is None:
                node[key] = {}  # an unset optional section (e.g. allocation) starts empty
            if not isinstance(node[key], dict):
                raise ConfigError(f"override {dotted}: {key} is not a section")
            node = node[key]
        node[leaf] = value
    return parse_config(raw, source="overrides")


def absolute_data_dir(config: ExperimentConfig, base: str | Path) -> ExperimentConfig:
    """A copy of `config` whose data_dir is absolute (resolved against `base` when relative)."""
    data_dir = Path(config.data_dir)
    if data_dir.is_absolute():
        return config
    return config.model_copy(update={"data_dir": (Path(base) / data_dir).resolve()})

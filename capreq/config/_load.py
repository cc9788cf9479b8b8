"""Reading a config: YAML files with errors naming file and field, and dotted `--set` overrides."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from capreq.config._checks import check_sizes
from capreq.config._schema import ExperimentConfig
from capreq.errors import ConfigError

NAN_MESSAGE = "not a number (NaN); give a number"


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
    raw = read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    for dotted, value in (overrides or {}).items():
        _set_dotted(raw, dotted, value)
    return parse_config(raw, source=str(path))


def read_yaml(path: Path) -> Any:
    """A YAML file's data; errors name the file: missing, a folder, not UTF-8, not YAML, a repeated key.

    Examples
    --------
    >>> import pathlib
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "twice.yaml"
    ...     _ = path.write_text("seed: 1\\nseed: 2\\n")
    ...     read_yaml(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: .../twice.yaml: line 2: duplicate key 'seed' (first on line 1); keep one
    """
    if not path.exists():
        raise ConfigError(f"{path}: config file not found")
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder, not a config file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8-sig")  # a UTF-8 byte-order mark is harmless
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {exc.start}: {data[exc.start : exc.start + 1]!r}); a binary "
            "file, or text in another encoding such as UTF-16: save it as UTF-8"
        ) from None
    if "\x00" in text:
        raise ConfigError(f"{path}: holds NUL bytes: a binary file, not a YAML config")
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader) or {}
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {_one_line(exc)}") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a mapping that repeats a key (plain YAML keeps the last one)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        """The mapping, after checking that no key appears twice."""
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key: the base class names it
                continue
            if first is not None:
                raise ConfigError(f"line {line}: duplicate key {key!r} (first on line {first}); keep one")
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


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
    _refuse_nan(raw, source)
    try:
        config = ExperimentConfig.model_validate(raw)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            field = ".".join(str(p) for p in err["loc"])
            if _is_nan(err.get("input")):  # pydantic reads "nan" as a float that fails every bound
                lines.append(f"{source}: {field}: {NAN_MESSAGE}")
                continue
            if not field or err["type"] == "value_error":
                # a cross-field check: its message starts with the field it names, relative to the
                # model that checks (the config: "learning.capability_mask[P]: ..."; a section,
                # whose field path comes first: "allocation." + "depot: ...")
                message = err["msg"].removeprefix("Value error, ")
                lines.append(f"{source}: {field + '.' if field else ''}{message}")
                continue
            lines.append(f"{source}: {field}: {err['msg']}")
        raise ConfigError("\n".join(lines)) from None
    _refuse_nan(config.model_dump(), source)  # a field without bounds takes "nan" as a float
    check_sizes(config, source)  # before any stage enumerates a space or builds a to-do list
    return config


def _is_nan(value: Any) -> bool:
    """Whether a value is NaN, or a string pydantic would read as NaN ("nan", "NaN")."""
    if isinstance(value, float):
        return math.isnan(value)
    return isinstance(value, str) and value.strip().lower() in ("nan", "+nan", "-nan")


def _refuse_nan(data: Any, source: str, where: str = "") -> None:
    """Refuse a NaN number anywhere in the config, naming its field (every bound is false for NaN)."""
    if isinstance(data, float) and math.isnan(data):
        raise ConfigError(f"{source}: {where}: {NAN_MESSAGE}")
    if isinstance(data, dict):
        for key, value in data.items():
            _refuse_nan(value, source, f"{where}.{key}" if where else str(key))
    elif isinstance(data, (list, tuple)):
        for n, value in enumerate(data):
            _refuse_nan(value, source, f"{where}.{n}")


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
            raise ConfigError(f"--set {pair!r}: value is not valid YAML: {_one_line(exc)}") from None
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


def _one_line(exc: Exception) -> str:
    """PyYAML's multi-line report (with its caret drawing) in one line."""
    return " ".join(str(exc).split())

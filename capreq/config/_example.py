"""A tiny example experiment for docstrings, tests and quick tries."""

from __future__ import annotations

from typing import Any

from capreq.config._load import parse_config
from capreq.config._schema import ExperimentConfig


def example_config(**sections: Any) -> ExperimentConfig:
    """A tiny valid experiment for examples and quick tries, like scikit-learn's toy datasets.

    Two agent types, a scout (fast, sees far, lifts nothing) and a light lifter (slow, picks a
    light block in 2 s); an explore task "look" (any team, 3.5 s) and a pick task "fetch" (lifters
    only, 15 s); two capabilities, perception "P" (both types) and light manipulation "ML" (the
    lifter), "look" requiring P and "fetch" ML. Up to 2 agents per type (8 "look" teams, 2 "fetch"
    teams), 2 trials per team in a 3 m region with a 60 s time cap, no MCAP traces, one worker, and
    no `allocation` section: the whole sweep simulates in well under a second, always the same
    (seed 0), and its labels tell the types apart.

    Parameters
    ----------
    **sections
        Top-level sections (or fields) that replace the default's whole, e.g.
        ``sim={"trials": 3}`` (the other sim fields then take their `SimConfig` defaults) or
        ``allocation={"task_locations": {...}}``; validated like a YAML config.

    Returns
    -------
    ExperimentConfig
        The validated config (experiment "demo", data_dir "data").

    Raises
    ------
    ConfigError
        When a section is invalid or unknown (``example_config: field.path: message``).

    Examples
    --------
    >>> config = example_config()
    >>> config.agent_type_names, config.task_names, config.learning.capabilities
    (['scout', 'lifter'], ['look', 'fetch'], ['P', 'ML'])
    >>> config.sim.trials, config.sim.region_m, config.sim.log_traces, config.sim.workers
    (2, 3.0, False, 1)
    >>> example_config(sim={"trials": 3}).sim.region_m  # a whole section replaced: its defaults
    6.0
    >>> example_config(seed=7, sampling={"max_per_type": 1}).sampling.max_per_type
    1
    >>> example_config(sim={"trials": 0})
    Traceback (most recent call last):
    ...
    capreq.errors.ConfigError: example_config: sim.trials: Input should be greater than or equal to 1
    """
    raw: dict[str, Any] = {
        "experiment": "demo",
        "agent_types": [
            {"name": "scout", "speed_mps": 1.0, "perception_range_m": 1.5},
            {
                "name": "lifter",
                "speed_mps": 0.5,
                "perception_range_m": 1.0,
                "manipulation": "light",
                "pick_time_s": {"light": 2.0},
            },
        ],
        "tasks": [
            {"name": "look", "kind": "explore", "threshold_s": 3.5},
            {"name": "fetch", "kind": "pick_light", "threshold_s": 15.0, "allowed_types": ["lifter"]},
        ],
        "sampling": {"max_per_type": 2},
        "sim": {"trials": 2, "region_m": 3.0, "time_cap_s": 60.0, "log_traces": False, "workers": 1},
        "learning": {
            "capabilities": ["P", "ML"],
            "capability_mask": {"P": ["scout", "lifter"], "ML": ["lifter"]},
            "requirement_mask": {"look": ["P"], "fetch": ["ML"]},
        },
    }
    return parse_config({**raw, **sections}, source="example_config")

"""The case study's reading of a learned model: the paper's qualitative findings and its Tables IV-V."""

from __future__ import annotations

import numpy as np
import pandas as pd

from capreq.config import ExperimentConfig
from capreq.model import CapabilityModel
from capreq.sim import can_lift


def story_checks(
    model: CapabilityModel, config: ExperimentConfig, *, perception: str = "P", light: str = "ML"
) -> dict[str, bool]:
    """The paper's qualitative findings, stated in terms of the agent types' physics (not their names).

    - perception: every type with the longest perception range learns more `perception` than every
      type with the shortest range (paper: smallbot 2 and largebot 3 over smallbot 1 and largebot 1);
    - light: among the types that lift light blocks, the fastest light picker learns more `light`
      manipulation than the slowest (paper: largebot 2 over largebot 3).

    Parameters
    ----------
    model : CapabilityModel
        The learned model.
    config : ExperimentConfig
        The agent types' physics (perception ranges, manipulation, pick times).
    perception : str, default "P"
        Name of the perception capability.
    light : str, default "ML"
        Name of the light-manipulation capability.

    Returns
    -------
    dict of str to bool
        "perception" and "light" for the capabilities the model has; a check is False when the
        types do not differ in that physics at all, and "light" is left out when fewer than two
        types lift light blocks or their pick times are equal.

    Examples
    --------
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> import numpy as np
    >>> from capreq.model import CapabilityModel
    >>> A, b = np.array([[0.8, 0.2], [0.0, 1.0]]), np.array([[1.0, 0.0], [0.0, 2.0]])
    >>> model = CapabilityModel(("scout", "lifter"), ("P", "ML"), ("look", "fetch"), A, b)
    >>> story_checks(model, config)  # the scout sees farther and learned more P; no "light": one light lifter
    {'perception': True}
    """
    out: dict[str, bool] = {}
    types = list(model.agent_types)
    by_name = {a.name: a for a in config.agent_types}
    if perception in model.capabilities:
        row = model.A[model.capabilities.index(perception)]
        ranges = np.array([by_name[t].perception_range_m for t in types])
        far, near = row[ranges == ranges.max()], row[ranges == ranges.min()]
        out["perception"] = bool(ranges.max() > ranges.min() and far.min() > near.max())
    if light in model.capabilities:
        row = model.A[model.capabilities.index(light)]
        lifters = [k for k, t in enumerate(types) if can_lift(by_name[t], "light")]
        times = [by_name[types[k]].pick_time_s.get("light", np.inf) for k in lifters]
        if len(lifters) >= 2 and min(times) < max(times):
            fast, slow = lifters[int(np.argmin(times))], lifters[int(np.argmax(times))]
            out["light"] = bool(row[fast] > row[slow])
    return out


def matrix_tables(model: CapabilityModel) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(A^T: agent types x capabilities, b^T: tasks x capabilities), like the paper's Tables IV-V.

    Parameters
    ----------
    model : CapabilityModel
        The learned model.

    Returns
    -------
    a_table : DataFrame
        A transposed, indexed by agent type, one column per capability.
    b_table : DataFrame
        b transposed, indexed by task, one column per capability.

    Examples
    --------
    >>> import numpy as np
    >>> from capreq.model import CapabilityModel
    >>> A, b = np.array([[0.8, 0.2]]), np.array([[1.0]])
    >>> model = CapabilityModel(("scout", "lifter"), ("P",), ("look",), A, b)
    >>> a_table, b_table = matrix_tables(model)
    >>> a_table.to_dict(), b_table.to_dict()
    ({'P': {'scout': 0.8, 'lifter': 0.2}}, {'P': {'look': 1.0}})
    """
    a_table = pd.DataFrame(model.A.T, index=list(model.agent_types), columns=list(model.capabilities))
    b_table = pd.DataFrame(model.b.T, index=list(model.tasks), columns=list(model.capabilities))
    return a_table, b_table

"""The learn stage: CapabilityLearner fit to the validity labels with the config's masks and settings.

The inputs (masks, arrays, the positives check) are in `_stage_inputs.py`, the report in
`_stage_report.py`, the bootstrap in `_stage_bootstrap.py`.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from capreq.config import ExperimentConfig
from capreq.learn._learner import CapabilityLearner
from capreq.learn._stage_inputs import check_positives, labelled_samples, masks_from_config
from capreq.learn._stage_report import learn_report
from capreq.model import CapabilityModel


def learn_from_labels(
    labels: pd.DataFrame, config: ExperimentConfig
) -> tuple[CapabilityModel, dict[str, Any]]:
    """The learn stage: fit A and b to the validity labels with the config's learner settings.

    The masks come from `masks_from_config`, the options (alpha_b, alpha_a, backend,
    use_negatives, negative_options, features, infer_pattern) from ``config.learning``;
    `CapabilityLearner` does the fit. With ``infer_pattern`` the data may give another number of
    capabilities than the config names: they are then called ``learned_0``, ``learned_1``, ...

    Parameters
    ----------
    labels : DataFrame
        The labels table (`capreq.trials.label_trials`): task, valid and one count column per
        agent type.
    config : ExperimentConfig
        The experiment config.

    Returns
    -------
    model : CapabilityModel
        The learned, named A and b (fit settings and LP statuses in ``meta``).
    report : dict
        JSON-ready summary (learn_report.json): settings, fit_seconds, label counts,
        negatives_accepted, training_error, per capability its status, objective and LP rows, per
        task its team counts and errors.

    Raises
    ------
    DataError
        When the labels table is malformed (see `labelled_samples`), or a task that requires a
        capability has no valid team (its requirement would be unbounded).
    ConfigError
        When the masks are unusable (see `masks_from_config`).

    Examples
    --------
    >>> import pandas as pd
    >>> from capreq.config import example_config
    >>> config = example_config()
    >>> labels = pd.DataFrame(
    ...     {
    ...         "task": ["look"] * 3 + ["fetch"] * 2,
    ...         "scout": [2, 0, 1, 0, 0],
    ...         "lifter": [0, 1, 0, 1, 2],
    ...         "valid": [True, True, False, False, True],
    ...     }
    ... )
    >>> model, report = learn_from_labels(labels, config)
    >>> model.predict(labels[["scout", "lifter"]].to_numpy(), list(labels["task"])).tolist()
    [True, True, False, False, True]
    >>> report["training_error"], [c["status"] for c in report["capabilities"]]
    (0.0, ['optimal', 'optimal'])
    """
    capability_mask, requirement_mask = masks_from_config(config)
    teams, tasks, valid = labelled_samples(labels, config)
    check_positives(tasks, valid, requirement_mask, config)
    learning = config.learning
    learner = CapabilityLearner(
        capability_mask,
        requirement_mask,
        alpha_b=learning.alpha_b,
        alpha_a=learning.alpha_a,
        backend=learning.backend,
        use_negatives=learning.use_negatives,
        negative_options=learning.negative_options.options() or None,
        features=learning.features,
        infer_pattern=learning.infer_pattern,
        n_capabilities=learning.n_capabilities,
    )
    learner.fit(teams, tasks, valid)
    model = learner.to_model(
        config.agent_type_names, _capability_names(learner, learning.capabilities), config.task_names
    )
    report = learn_report(learner, model, teams, tasks, valid, config)
    if learning.infer_pattern:  # the model view shows the inferred pattern beside the given one
        model.meta["pattern"] = report["pattern"]
    return model, report


def _capability_names(learner: CapabilityLearner, configured: list[str]) -> list[str]:
    """The config's capability names, or learned_0... when an inferred pattern has another count."""
    n_learned = learner.capabilities_.shape[0]
    if n_learned == len(configured):
        return list(configured)
    return [f"learned_{c}" for c in range(n_learned)]

"""Learning A and b from labelled teams: the paper's per-capability LPs and their extensions.

`CapabilityLearner` is the estimator (scikit-learn style: options in `__init__`, `fit` returns
self, learned attributes end in `_`); `learn_from_labels` is the learn stage (masks from the
config, then the learner); `negatives/` also learns from the invalid teams. See docs/learning.md.
"""

from __future__ import annotations

from capreq.learn._active import ActiveSampler
from capreq.learn._learner import (
    BACKENDS,
    CapabilityLearner,
    NoCapableTypeError,
    NoPositiveTeamError,
)
from capreq.learn._samples import predict_sparse
from capreq.learn._stage import labelled_samples, learn_from_labels, masks_from_config
from capreq.learn.negatives import NegativeFit, fit_with_negatives

__all__ = [
    "BACKENDS",
    "ActiveSampler",
    "CapabilityLearner",
    "NegativeFit",
    "NoCapableTypeError",
    "NoPositiveTeamError",
    "fit_with_negatives",
    "labelled_samples",
    "learn_from_labels",
    "masks_from_config",
    "predict_sparse",
]

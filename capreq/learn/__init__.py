"""Learning A and b from labelled teams: the paper's per-capability LPs and their extensions.

`CapabilityLearner` is the estimator (scikit-learn style: options in `__init__`, `fit` returns
self, learned attributes end in `_`); `learn_from_labels` is the learn stage (masks from the
config, then the learner); `ModelBootstrap` refits on bootstrap replicates (docs/uncertainty.md);
`negatives/` also learns from the invalid teams; `infer_patterns` searches the sparsity patterns
when they are unknown or wrong. See docs/learning.md.
"""

from __future__ import annotations

from capreq.learn._active import ActiveSampler
from capreq.learn._bootstrap import ModelBootstrap, acceptance, agents_alone, bootstrap_tables
from capreq.learn._implied import IMPLIED_COLUMNS, implied_counts, sampler_from_labels
from capreq.learn._learner import (
    BACKENDS,
    CapabilityLearner,
    NoCapableTypeError,
    NoPositiveTeamError,
)
from capreq.learn._pattern_search import PatternNotLearnableError, PatternResult, infer_patterns
from capreq.learn._samples import predict_sparse
from capreq.learn._stage import learn_from_labels
from capreq.learn._stage_bootstrap import bootstrap_from_labels, bootstrap_samples
from capreq.learn._stage_inputs import labelled_samples, masks_from_config
from capreq.learn.negatives import NegativeFit, fit_with_negatives

__all__ = [
    "BACKENDS",
    "IMPLIED_COLUMNS",
    "ActiveSampler",
    "CapabilityLearner",
    "ModelBootstrap",
    "NegativeFit",
    "NoCapableTypeError",
    "NoPositiveTeamError",
    "PatternNotLearnableError",
    "PatternResult",
    "acceptance",
    "agents_alone",
    "bootstrap_from_labels",
    "bootstrap_samples",
    "bootstrap_tables",
    "fit_with_negatives",
    "implied_counts",
    "infer_patterns",
    "labelled_samples",
    "learn_from_labels",
    "masks_from_config",
    "predict_sparse",
    "sampler_from_labels",
]

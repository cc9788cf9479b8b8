"""The capability model: agent capabilities A (C x K), task requirements b (C x M), and predict().

The class (`_model.py`), the features a capability is computed from, counts or level weights
(`_features.py`), the checks of a model.json read back (`_json.py`) and the reading of an
experiment's model from its folder (`_load.py`).
"""

from capreq.model._features import DEFAULT_TOL, FEATURES, level_capability, level_features, predict_valid
from capreq.model._load import has_model, load_model
from capreq.model._model import CapabilityModel

__all__ = [
    "DEFAULT_TOL",
    "FEATURES",
    "CapabilityModel",
    "has_model",
    "level_capability",
    "level_features",
    "load_model",
    "predict_valid",
]

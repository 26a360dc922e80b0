"""TensorDict-native building blocks of ACT / AE-ACT / MAE-ACT, composed by :func:`build_policy`."""

from maeact.modules.backbone import BackboneWeightsError, BackboneWeightsNotFoundError
from maeact.modules.config import BackboneConfig, ModelConfig
from maeact.modules.executors import ChunkExecutor, TemporalEnsemble
from maeact.modules.policy import build_policy, parameter_groups
from maeact.modules.summary import format_parameter_table, parameter_table

__all__ = [
    "BackboneConfig",
    "BackboneWeightsError",
    "BackboneWeightsNotFoundError",
    "ChunkExecutor",
    "ModelConfig",
    "TemporalEnsemble",
    "build_policy",
    "format_parameter_table",
    "parameter_groups",
    "parameter_table",
]

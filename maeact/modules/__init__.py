"""TensorDict-native building blocks of ACT / AE-ACT / MAE-ACT, composed by :func:`build_policy`.

The names are imported on first use (PEP 562), so ``maeact.modules.config`` (what recipe validation needs) loads
without torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from maeact.lazy import lazy_exports

if TYPE_CHECKING:
    from maeact.modules.backbone import BackboneWeightsError, BackboneWeightsNotFoundError
    from maeact.modules.config import BackboneConfig, ModelConfig
    from maeact.modules.executors import ChunkExecutor, TemporalEnsemble
    from maeact.modules.policy import build_policy, parameter_groups
    from maeact.modules.summary import format_parameter_table, parameter_table

_WHERE = {
    "BackboneConfig": "config",
    "BackboneWeightsError": "backbone",
    "BackboneWeightsNotFoundError": "backbone",
    "ChunkExecutor": "executors",
    "ModelConfig": "config",
    "TemporalEnsemble": "executors",
    "build_policy": "policy",
    "format_parameter_table": "summary",
    "parameter_groups": "policy",
    "parameter_table": "summary",
}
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


__getattr__, __dir__ = lazy_exports(__name__, _WHERE)

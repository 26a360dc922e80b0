"""Training losses: one torchrl ``LossModule`` per term of the paper, composed by :func:`build_loss`.

Every term reads a tensordict the policy has already been run on and returns ``loss_<name>`` plus detached
metrics; each is computed per task and summed over the tasks present in the batch (Eq. 17).

The names are imported on first use (PEP 562): ``maeact.config`` validates a recipe's ``loss`` section through
``maeact.losses.config`` alone, so a bad recipe key is reported before torch and torchrl are loaded (~1 s, not ~9).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from maeact.lazy import lazy_exports

if TYPE_CHECKING:
    from maeact.losses.compose import MAEACTLoss, build_loss, resolve_loss_class
    from maeact.losses.config import ExtraLossConfig, LossConfig, validate_loss_config
    from maeact.losses.kl import KLLoss
    from maeact.losses.latent import LatentDisentanglementLoss
    from maeact.losses.prototype import PrototypeLoss
    from maeact.losses.recon import ReconstructionLoss

_WHERE = {
    "ExtraLossConfig": "config",
    "KLLoss": "kl",
    "LatentDisentanglementLoss": "latent",
    "LossConfig": "config",
    "MAEACTLoss": "compose",
    "PrototypeLoss": "prototype",
    "ReconstructionLoss": "recon",
    "build_loss": "compose",
    "resolve_loss_class": "compose",
    "validate_loss_config": "config",
}
__all__ = [
    "ExtraLossConfig",
    "KLLoss",
    "LatentDisentanglementLoss",
    "LossConfig",
    "MAEACTLoss",
    "PrototypeLoss",
    "ReconstructionLoss",
    "build_loss",
    "resolve_loss_class",
    "validate_loss_config",
]


__getattr__, __dir__ = lazy_exports(__name__, _WHERE)

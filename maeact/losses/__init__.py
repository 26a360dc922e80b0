"""Training losses: one torchrl ``LossModule`` per term of the paper, composed by :func:`build_loss`.

Every term reads a tensordict the policy has already been run on and returns ``loss_<name>`` plus detached
metrics; each is computed per task and summed over the tasks present in the batch (Eq. 17).
"""

from maeact.losses.compose import MAEACTLoss, build_loss, resolve_loss_class
from maeact.losses.config import ExtraLossConfig, LossConfig, validate_loss_config
from maeact.losses.kl import KLLoss
from maeact.losses.latent import LatentDisentanglementLoss
from maeact.losses.prototype import PrototypeLoss
from maeact.losses.recon import ReconstructionLoss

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

"""Configuration of the training loss (``loss.*`` in a recipe).

Plain dataclasses so ``OmegaConf.structured(LossConfig)`` types every field and rejects unknown keys. The
defaults are ACT's objective (L1 + 10 KL) plus the prototype CE wherever the policy has a prototype; the K
rows of the paper's ablation turn ``latent`` on. :func:`validate_loss_config` holds the cross-field rules, so
a recipe that cannot mean what it says fails before training starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING


@dataclass
class ExtraLossConfig:
    """A user loss term resolved by import path and added to the total with its weight.

    Examples:
        >>> from maeact.losses import ExtraLossConfig
        >>> ExtraLossConfig(target="my_pkg.smooth:ActionSmoothness", weight=0.1, kwargs={"order": 2}).weight
        0.1
    """

    target: str = MISSING
    """Import path of a ``LossModule`` subclass: ``"pkg.module:ClassName"`` or ``"pkg.module.ClassName"``."""
    weight: float = 1.0
    """Factor on every ``loss*`` entry the term returns."""
    kwargs: dict[str, Any] = field(default_factory=dict)
    """Constructor keyword arguments (``num_tasks`` is passed too when the constructor takes it)."""


@dataclass
class LossConfig:
    """Which terms make the total loss (Eq. 17) and with what weights. Weights are unitless factors.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> from maeact.losses import LossConfig
        >>> cfg = OmegaConf.merge(OmegaConf.structured(LossConfig), {"latent": True})  # a K row
        >>> cfg.latent, cfg.kl_weight, cfg.symkl_max
        (True, 10.0, 10.0)
    """

    recon: bool = True
    """Masked L1 action reconstruction (Eq. 1)."""
    recon_weight: float = 1.0
    """Weight of ``loss_recon``."""

    kl: bool = True
    """KL of the CVAE posterior to N(0, I) (Eq. 2). With ``latent`` on it is not built as its own term: the
    latent term's KL-Gaussian half (Eq. 5) is the same per-task KL and takes ``kl_weight``."""
    kl_weight: float = 10.0
    """Weight of the KL to N(0, I), ACT's beta; with ``latent`` on, the weight of Eq. 5 in ``loss_latent``."""
    kl_free_bits: float = 0.0
    """Free bits of the KL to N(0, I) (plain ``kl`` and Eq. 5 alike), in nats per latent dimension and task:
    each dimension's task-mean KL counts as at least this much, so the prior stops pulling below it. 0 is
    ACT's KL. The K rows' symKL is inert on a posterior that KL weight 10 collapsed onto N(0, I) (a K variant
    of the study: e.g. 0.1 nats x 32 dims leaves room for the tasks' latents to separate)."""

    latent: bool = False
    """Latent disentanglement (Eq. 15 = symKL, Eq. 4, + KL-Gaussian, Eq. 5); replaces the plain ``kl`` term.
    On for the paper's K rows."""
    latent_weight: float = 1.0
    """Weight of ``loss_latent`` as a whole (multiplies both halves)."""
    symkl_weight: float = 1.0
    """Weight of the symKL half (Eq. 4) inside ``loss_latent``."""
    symkl_max: float | None = 10.0
    """Saturation of each task pair's symmetric KL, in nats: J -> symkl_max * tanh(J / symkl_max). symKL is
    maximised, so without a bound its loss is unbounded below (posterior variances collapse and means fly
    apart). 10 nats ~ two equal-variance Gaussians 4.5 standard deviations apart (about 1% overlap): the
    tasks are already told apart, further separation earns nothing. ``null`` = the paper's raw, unbounded
    objective."""

    prototype: bool | None = None
    """Task cross-entropy of the prototype (Eq. 16). ``null`` = on exactly when the policy writes task logits
    (the prototype exists); ``true`` = required (error if the policy has no prototype); ``false`` = off."""
    prototype_weight: float = 1.0
    """Weight of ``loss_prototype``."""

    extra: list[ExtraLossConfig] = field(default_factory=list)
    """User terms, e.g. ``[{target: "my_pkg.losses:SmoothnessLoss", weight: 0.5, kwargs: {order: 2}}]``."""


_WEIGHTS = ("recon_weight", "kl_weight", "latent_weight", "symkl_weight", "prototype_weight")


def validate_loss_config(cfg: LossConfig, num_tasks: int) -> None:
    """Raise ``ValueError`` with a one-line reason when the configuration is contradictory."""
    if num_tasks < 1:
        raise ValueError(f"num_tasks must be >= 1, got {num_tasks}")
    for name in _WEIGHTS:
        value = getattr(cfg, name)
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"loss.{name} must be a finite number >= 0, got {value}")
    if not (math.isfinite(cfg.kl_free_bits) and cfg.kl_free_bits >= 0):
        raise ValueError(f"loss.kl_free_bits must be a finite number >= 0, got {cfg.kl_free_bits}")
    if cfg.symkl_max is not None and not (math.isfinite(cfg.symkl_max) and cfg.symkl_max > 0):
        raise ValueError(f"loss.symkl_max must be > 0 (or null for no bound), got {cfg.symkl_max}")
    if cfg.latent and not cfg.kl:
        raise ValueError(
            "loss.latent=true replaces the plain kl term and contains its KL (Eq. 5, weighted by "
            "loss.kl_weight); loss.kl=false would silently drop it: keep loss.kl=true, or set "
            "loss.kl_weight=0 to train symKL without the prior"
        )
    for i, extra in enumerate(cfg.extra):
        if not isinstance(extra.target, str) or extra.target in ("", MISSING):
            raise ValueError(f"loss.extra[{i}].target is required, e.g. 'my_pkg.my_mod:MyLoss'")
        if not math.isfinite(extra.weight):
            raise ValueError(f"loss.extra[{i}].weight must be finite, got {extra.weight}")
    if not (cfg.recon or cfg.kl or cfg.latent or cfg.prototype or cfg.extra):
        raise ValueError("every loss term is off: enable at least one of recon, kl, latent, prototype, extra")

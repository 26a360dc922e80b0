"""One optimiser step as a torchrl ``OptimizationStepper``: loss, backward, gradient mean over ranks, clip, AdamW.

torchrl's own ``MixedPrecisionOptimizationStepper`` clips before any cross-rank reduction could run and skips a
non-finite step locally, which would desynchronise the ranks of a data-parallel job; this stepper averages the
gradients first (so clipping sees the global gradient) and fails loudly on a non-finite loss.
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torchrl.trainers import OptimizationStepper, Trainer

from maeact.config import TrainConfig
from maeact.modules import parameter_groups
from maeact.training.dist import DistContext


def build_optimizer(policy: nn.Module, cfg: TrainConfig, device: torch.device) -> torch.optim.AdamW:
    """AdamW with two parameter groups: the image backbone at ``lr_backbone``, the rest at ``lr`` (ACT's)."""
    groups = parameter_groups(policy, lr=cfg.lr, backbone_lr=cfg.lr_backbone)
    return torch.optim.AdamW(groups, lr=cfg.lr, weight_decay=cfg.weight_decay, fused=_fused_ok(device))


def _fused_ok(device: torch.device) -> bool:
    """The fused AdamW kernel exists for CUDA and (torch >= 2.4) the CPU."""
    return device.type in ("cuda", "cpu")


class TrainStepper(OptimizationStepper):
    """Forward (bf16 autocast when ``amp``), backward, DDP gradient mean, optional global-norm clip, step.

    Returns the loss module's detached outputs plus ``grad_norm`` (before clipping).
    """

    def __init__(
        self,
        optimizer: torch.optim.Optimizer,
        *,
        device: torch.device,
        amp: bool = False,
        grad_clip: float | None = None,
        dist: DistContext | None = None,
    ) -> None:
        self.optimizer = optimizer
        self.device_type = device.type
        self.amp = amp
        self.grad_clip = grad_clip
        self.dist = dist or DistContext()
        self.params = [p for group in optimizer.param_groups for p in group["params"]]
        self.steps_done = 0

    def step(self, trainer: Trainer, sub_batch: TensorDictBase) -> TensorDictBase:
        with torch.autocast(self.device_type, dtype=torch.bfloat16, enabled=self.amp):
            losses = trainer.compute_loss(sub_batch)
        loss = sum(value for key, value in losses.items() if key.startswith("loss"))
        if not torch.isfinite(loss).item():
            raise RuntimeError(
                f"the training loss is {loss.item()} at step {self.steps_done + 1} "
                f"({_loss_terms(losses)}); lower train.lr or set train.grad_clip"
            )
        loss.backward()
        self.dist.average_gradients(self.params)
        grads = [p.grad for p in self.params if p.grad is not None]
        grad_norm = torch.nn.utils.get_total_norm(grads) if grads else torch.zeros(())
        if self.grad_clip is not None and grads:
            torch.nn.utils.clip_grads_with_norm_(self.params, self.grad_clip, grad_norm)
        self.optimizer.step()
        self.optimizer.zero_grad(set_to_none=True)
        self.steps_done += 1
        out = losses.detach()
        out["grad_norm"] = grad_norm.detach()
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"optimizer": self.optimizer.state_dict(), "steps_done": self.steps_done}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.optimizer.load_state_dict(state_dict["optimizer"])
        self.steps_done = int(state_dict.get("steps_done", 0))


def _loss_terms(losses: TensorDict) -> str:
    terms = [f"{k}={v.item():.4g}" for k, v in losses.items() if k.startswith("loss") and v.numel() == 1]
    return ", ".join(terms) if terms else "no loss terms"

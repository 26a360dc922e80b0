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
from torch.nn.utils import parameters_to_vector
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
        grad_method: str = "sum",
        cosine_every: int = 0,
    ) -> None:
        if grad_method not in ("sum", "pcgrad"):
            raise ValueError(f"grad_method must be sum|pcgrad, got {grad_method!r}")
        self.grad_method = grad_method
        self.cosine_every = cosine_every
        self.optimizer = optimizer
        self.device_type = device.type
        self.amp = amp
        self.grad_clip = grad_clip
        self.dist = dist or DistContext()
        self.params = [p for group in optimizer.param_groups for p in group["params"]]
        self.steps_done = 0

    def _needs_task_grads(self) -> bool:
        if self.grad_method == "pcgrad":
            return True
        return self.cosine_every > 0 and (self.steps_done + 1) % self.cosine_every == 0

    def step(self, trainer: Trainer, sub_batch: TensorDictBase) -> TensorDictBase:
        per_task = self._needs_task_grads()
        loss_module = trainer.loss_module
        loss_module.per_task = per_task
        try:
            with torch.autocast(self.device_type, dtype=torch.bfloat16, enabled=self.amp):
                losses = trainer.compute_loss(sub_batch)
        finally:
            loss_module.per_task = False
        task_losses = losses.pop("task_losses") if per_task else None
        loss = sum(value for key, value in losses.items() if key.startswith("loss"))
        if not torch.isfinite(loss).item():
            raise RuntimeError(
                f"the training loss is {loss.item()} at step {self.steps_done + 1} "
                f"({_loss_terms(losses)}); lower train.lr or set train.grad_clip"
            )
        cosine = None
        if task_losses is None:
            loss.backward()
        else:
            cosine = self._task_backward(loss, task_losses)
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
        if cosine is not None:
            out["grad_cosine"] = cosine
        return out

    def _task_backward(self, loss: torch.Tensor, task_losses: torch.Tensor) -> torch.Tensor:
        """Gradients from the tasks' losses one by one; their mean pairwise cosine is returned.

        ``sum``: ``loss.backward()`` as usual (the per-task gradients only feed the cosine). ``pcgrad``: each
        task's gradient drops its component along every other task's gradient it conflicts with (negative dot
        product; other tasks in random order), the projected gradients are summed, and the cross-task part of
        the loss (``loss - sum(task_losses)``, e.g. symKL) adds its own gradient unchanged.
        """
        params = [p for p in self.params if p.requires_grad]
        grads = task_gradients(task_losses, params)
        cosine = mean_pairwise_cosine(grads)
        if self.grad_method == "sum":
            loss.backward()
            return cosine
        combined = pcgrad(grads)
        cross = loss - task_losses.sum()
        if cross.requires_grad:
            cross.backward()
        offset = 0
        for p in params:
            n = p.numel()
            g = combined[offset : offset + n].view_as(p)
            p.grad = g.clone() if p.grad is None else p.grad.add_(g)
            offset += n
        return cosine

    def state_dict(self) -> dict[str, Any]:
        return {"optimizer": self.optimizer.state_dict(), "steps_done": self.steps_done}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.optimizer.load_state_dict(state_dict["optimizer"])
        self.steps_done = int(state_dict.get("steps_done", 0))


def pcgrad(grads: list[torch.Tensor], generator: torch.Generator | None = None) -> torch.Tensor:
    """PCGrad (Yu et al., 2020): project each task's flat gradient off the others it conflicts with, then sum.

    Examples:
        >>> import torch
        >>> pcgrad([torch.tensor([1.0, 0.0]), torch.tensor([-1.0, 1.0])]).tolist()
        [0.5, 1.5]
    """
    projected = []
    for i, g in enumerate(grads):
        g = g.clone()
        others = [j for j in range(len(grads)) if j != i]
        order = torch.randperm(len(others), generator=generator).tolist() if len(others) > 1 else range(len(others))
        for k in order:
            h = grads[others[k]]
            dot = torch.dot(g, h)
            if dot < 0:
                g -= dot / h.pow(2).sum().clamp_min(1e-20) * h
        projected.append(g)
    return torch.stack(projected).sum(0)


def task_gradients(task_losses: torch.Tensor, params: list[torch.Tensor]) -> list[torch.Tensor]:
    """The flat gradient of each task's loss w.r.t. ``params`` (zeros where a task does not reach a parameter);
    the graph is kept, so the total loss can still be backpropagated afterwards."""
    grads = []
    for t in range(task_losses.numel()):
        g = torch.autograd.grad(task_losses[t], params, retain_graph=True, allow_unused=True)
        grads.append(
            parameters_to_vector([x if x is not None else torch.zeros_like(p) for x, p in zip(g, params, strict=True)])
        )
    return grads


def mean_pairwise_cosine(grads: list[torch.Tensor]) -> torch.Tensor:
    values = [
        torch.nn.functional.cosine_similarity(grads[i], grads[j], dim=0)
        for i in range(len(grads))
        for j in range(i + 1, len(grads))
    ]
    return torch.stack(values).mean().detach() if values else torch.full((), float("nan"))


def _loss_terms(losses: TensorDict) -> str:
    terms = [f"{k}={v.item():.4g}" for k, v in losses.items() if k.startswith("loss") and v.numel() == 1]
    return ", ".join(terms) if terms else "no loss terms"

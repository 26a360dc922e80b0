"""Decoder query bank: ACT's learned positions, or action expert embeddings (AE, Eq. 10-11; MAE, Eq. 12-13).

Training-time gradient routing (paper, "Model Training"): for a sample of task t only its own expert embedding
e_t receives gradient; every other e_i enters detached, so psi still learns through the mixture weights but one
task's data never moves another task's embedding. The label ``task_id`` is read only for this routing (and for
``selection: teacher``) and only in training mode; in eval mode it is never looked at.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import Tensor, nn


class PositionalQueries(nn.Module):
    """ACT's query positions: one learned embedding per chunk step, shared by all samples.

    Reads ``("encoder", "memory")`` [B, T, D] (for the batch size only). Writes ``"queries"`` [B, C, D].
    """

    component: ClassVar[str] = "queries"

    def __init__(self, chunk_size: int, dim: int) -> None:
        super().__init__()
        self.query_embed = nn.Embedding(chunk_size, dim)

    def forward(self, memory: Tensor) -> Tensor:
        return self.query_embed.weight.expand(memory.shape[0], -1, -1)


class ExpertQueries(nn.Module):
    """Action expert embeddings phi in R^{N x C x 2D}, e_i = W_i phi_i in R^{C x D} (Eq. 10).

    ``expert`` (AE): queries = e_{argmax psi} (Eq. 11). ``mixture`` (MAE): queries = sum_i psi_i e_i (Eq. 12-13).
    With ``teacher=True`` the expert selection uses ``task_id`` in training (the mixture always weights by psi).
    Reads ``("task", "probs")`` [B, N] and, in training only, ``"task_id"`` [B] (optional).
    Writes ``"queries"`` [B, C, D].
    """

    component: ClassVar[str] = "queries"

    def __init__(self, num_tasks: int, chunk_size: int, dim: int, mixture: bool, teacher: bool = False) -> None:
        super().__init__()
        self.mixture = mixture
        self.teacher = teacher
        self.phi = nn.Parameter(torch.randn(num_tasks, chunk_size, 2 * dim))
        self.proj = nn.ModuleList(nn.Linear(2 * dim, dim) for _ in range(num_tasks))
        self._frozen: dict[tuple, Tensor] | None = None  # e per autocast setting, once frozen

    def freeze(self) -> None:
        """Promise that the weights no longer change (a checkpoint loaded for rollouts): e, which depends on the
        parameters alone, is then computed once per autocast setting and reused in eval mode without grad. Its
        N projections of [C, 2D] were ~30% of a six-task D 256 policy's forward pass; the reuse is exact (the
        same kernels on the same inputs). ``train()`` and ``load_state_dict`` drop it. (Not keyed on the
        parameters' version counters: a fused AdamW step and ``.data`` writes change weights without bumping
        them.)"""
        self._frozen = {}

    def train(self, mode: bool = True) -> ExpertQueries:
        if mode:
            self._frozen = None
        return super().train(mode)

    def _load_from_state_dict(self, *args, **kwargs) -> None:
        self._frozen = None
        super()._load_from_state_dict(*args, **kwargs)

    def expert_embeddings(self) -> Tensor:
        """e = [W_1 phi_1, ..., W_N phi_N]: [N, C, D] (computed once when frozen, see :meth:`freeze`)."""
        if self._frozen is None or self.training or torch.is_grad_enabled():
            return self._project()
        device = self.phi.device.type
        key = (torch.is_autocast_enabled(device), torch.get_autocast_dtype(device))
        if key not in self._frozen:
            self._frozen[key] = self._project()
        return self._frozen[key]

    def _project(self) -> Tensor:
        return torch.stack([proj(phi) for proj, phi in zip(self.proj, self.phi, strict=True)])

    def forward(self, probs: Tensor, task_id: Tensor | None = None) -> Tensor:
        e = self.expert_embeddings()
        if not self.training or task_id is None:  # inference: task_id is never looked at
            if self.mixture:
                return torch.einsum("bn,ncd->bcd", probs, e)
            return e[probs.argmax(dim=-1)]
        task_id = task_id.reshape(-1).long()
        if self.mixture:
            own = nn.functional.one_hot(task_id, e.shape[0]).to(probs.dtype)
            return torch.einsum("bn,ncd->bcd", probs * own, e) + torch.einsum(
                "bn,ncd->bcd", probs * (1 - own), e.detach()
            )
        selected = task_id if self.teacher else probs.argmax(dim=-1)
        is_own = (selected == task_id).view(-1, 1, 1)
        return torch.where(is_own, e[selected], e.detach()[selected])


def freeze_for_inference(policy: nn.Module) -> nn.Module:
    """:meth:`ExpertQueries.freeze` every query bank of ``policy`` (in place; returned for chaining): for a
    policy whose weights stay fixed while it acts, e.g. a checkpoint loaded for evaluation."""
    for module in policy.modules():
        if isinstance(module, ExpertQueries):
            module.freeze()
    return policy

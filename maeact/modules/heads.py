"""Action head bank: ACT's shared Linear, or one Linear per task chosen by the prototype (Eq. 14).

Both carry ACT's is_pad head (Linear(D, 1)), which predicts whether a chunk step lies past the episode end.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import Tensor, nn


class SharedHead(nn.Module):
    """One action head for every task (ACT).

    Reads ``("decoder", "hidden")`` [B, C, D]. Writes ``"action_pred"`` [B, C, A], ``"is_pad_pred"`` [B, C] logits.
    """

    component: ClassVar[str] = "heads"

    def __init__(self, dim: int, action_dim: int) -> None:
        super().__init__()
        self.action_head = nn.Linear(dim, action_dim)
        self.is_pad_head = nn.Linear(dim, 1)

    def forward(self, hidden: Tensor) -> tuple[Tensor, Tensor]:
        return self.action_head(hidden), self.is_pad_head(hidden).squeeze(-1)


class TaskHeads(nn.Module):
    """Task-aware heads: a_hat = Linear_{tau}(f'_dec) with tau = argmax psi (Eq. 8, 14).

    With ``teacher=True`` tau is the label ``task_id`` in training. In eval mode ``task_id`` is never looked at.
    Reads ``("decoder", "hidden")`` [B, C, D], ``("task", "probs")`` [B, N], ``"task_id"`` [B] (training only,
    optional). Writes ``"action_pred"`` [B, C, A], ``"is_pad_pred"`` [B, C] logits.
    """

    component: ClassVar[str] = "heads"

    def __init__(self, dim: int, action_dim: int, num_tasks: int, teacher: bool = False) -> None:
        super().__init__()
        self.teacher = teacher
        self.action_heads = nn.ModuleList(nn.Linear(dim, action_dim) for _ in range(num_tasks))
        self.is_pad_head = nn.Linear(dim, 1)

    def forward(self, hidden: Tensor, probs: Tensor, task_id: Tensor | None = None) -> tuple[Tensor, Tensor]:
        if self.training and self.teacher and task_id is not None:
            tau = task_id.reshape(-1).long()
        else:
            tau = probs.argmax(dim=-1)
        weight = torch.stack([head.weight for head in self.action_heads])[tau]  # [B, A, D]
        bias = torch.stack([head.bias for head in self.action_heads])[tau]  # [B, A]
        action = torch.einsum("bcd,bad->bca", hidden, weight) + bias.unsqueeze(1)
        return action, self.is_pad_head(hidden).squeeze(-1)

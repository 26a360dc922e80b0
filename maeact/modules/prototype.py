"""Task prototype psi: the task identifier the policy uses instead of a task ID (Eq. 8, 16)."""

from __future__ import annotations

from typing import ClassVar

from torch import Tensor, nn


class TaskPrototype(nn.Module):
    """psi(o_t, z): mean-pool of the encoder memory -> Linear(D, N) -> logits; probs = softmax(logits).

    The argmax of probs is the task the policy believes it runs (Eq. 8); probs weight the mixture (Eq. 12);
    the logits feed the prototype cross-entropy (Eq. 16). Mean-pooling is our choice (the paper only says
    "a linear layer followed by a softmax" on the encoded features).
    With ``detach`` the pooled memory is cut from the graph: the cross-entropy trains the classifier alone and
    leaves the shared encoder to the action losses (``model.prototype_detach``).
    Reads ``("encoder", "memory")`` [B, T, D]. Writes ``("task", "logits")``, ``("task", "probs")`` [B, N].
    """

    component: ClassVar[str] = "prototype"

    def __init__(self, dim: int, num_tasks: int, detach: bool = False) -> None:
        super().__init__()
        self.classifier = nn.Linear(dim, num_tasks)
        self.detach = detach

    def forward(self, memory: Tensor) -> tuple[Tensor, Tensor]:
        pooled = memory.mean(dim=1)
        logits = self.classifier(pooled.detach() if self.detach else pooled)
        return logits, logits.softmax(dim=-1)

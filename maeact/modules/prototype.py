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
        self.num_tasks = num_tasks
        self.classifier = nn.Linear(dim, num_tasks)
        self.detach = detach

    def forward(self, memory: Tensor) -> tuple[Tensor, Tensor]:
        pooled = memory.mean(dim=1)
        logits = self.classifier(pooled.detach() if self.detach else pooled)
        return logits, logits.softmax(dim=-1)


class ObjectPrototype(nn.Module):
    """psi(objects): the normalised object state -> Linear(S, D) -> ReLU -> Linear(D, N) -> logits, probs.

    Not the paper's psi (Eq. 8 reads the encoded features): ``model.prototype_input=objects``, state-only. Its
    cross-entropy trains only its own MLP, and what it reads is the scene, never the arms: a belief the policy's
    own motion cannot confirm. The object slots (and presence flags, with ``data.presence_flags``) tell the six
    tasks apart before any arm moves: which objects exist (an absent one's slot is exactly zero) and on which side
    they start. Reads ``("observation", "env_state")`` [B, S], or with ``model.prototype_input=start``
    ``("observation", "env_state_start")``, the episode's first object state (the belief is then fixed for the
    episode). Writes what :class:`TaskPrototype` writes.
    """

    component: ClassVar[str] = "prototype"

    def __init__(self, state_dim: int, dim: int, num_tasks: int) -> None:
        super().__init__()
        self.num_tasks = num_tasks
        self.classifier = nn.Sequential(nn.Linear(state_dim, dim), nn.ReLU(), nn.Linear(dim, num_tasks))

    def forward(self, objects: Tensor) -> tuple[Tensor, Tensor]:
        logits = self.classifier(objects)
        return logits, logits.softmax(dim=-1)

"""Task cross-entropy of the task prototype psi (Eq. 16), per task (Eq. 17)."""

from __future__ import annotations

from dataclasses import dataclass

import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from maeact.losses.recon import per_task_metrics, task_means, task_metric_names


class PrototypeLoss(LossModule):
    r"""Teach the prototype :math:`\psi` to name the task of each sample (Eq. 16), per task (Eq. 17).

    With :math:`\psi_b = \mathrm{softmax}(\ell_b)` the prototype's probabilities and :math:`t_b` the label:

    .. math::

        \mathcal{L}_{proto} = \sum_{i \in \text{present}} \frac{1}{|S_i|} \sum_{b \in S_i} -\log \psi_{b, t_b}

    computed from the logits (log-softmax) for numerical stability. Summing per-task means weighs every task
    the same, so a task with few samples in the batch is not out-voted.

    Keys read (rename with :meth:`set_keys`): ``("task", "logits")`` [B, N], ``task_id`` [B].

    Keys written: ``loss_prototype`` (scalar, with grad); detached metrics ``task_ce`` (mean over all
    samples), ``task_accuracy`` (argmax of psi == label, over all samples), ``task_ce_task<i>`` and
    ``task_accuracy_task<i>`` (NaN where task ``i`` is absent).

    Args:
        num_tasks: N, the number of tasks the ids index (and the width of the logits).

    Examples:
        >>> import math, torch
        >>> from tensordict import TensorDict
        >>> from maeact.losses import PrototypeLoss
        >>> td = TensorDict(
        ...     {("task", "logits"): torch.tensor([[0.0, 0.0], [5.0, 0.0]]), "task_id": torch.tensor([0, 1])},
        ...     batch_size=[2],
        ... )
        >>> out = PrototypeLoss(num_tasks=2)(td)
        >>> round(out["task_ce_task0"].item(), 4) == round(math.log(2), 4), out["task_accuracy_task1"].item()
        (True, 0.0)
    """

    @dataclass
    class _AcceptedKeys:
        """Tensordict keys read by :class:`PrototypeLoss`."""

        task_logits: NestedKey = ("task", "logits")
        task_id: NestedKey = "task_id"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys

    def __init__(self, num_tasks: int) -> None:
        super().__init__()
        self.num_tasks = num_tasks

    @property
    def in_keys(self) -> list[NestedKey]:
        return [self.tensor_keys.task_logits, self.tensor_keys.task_id]

    @property
    def out_keys(self) -> list[str]:
        return [
            "loss_prototype",
            "task_ce",
            "task_accuracy",
            *task_metric_names(["task_ce", "task_accuracy"], self.num_tasks),
        ]

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        k = self.tensor_keys
        task_id = tensordict.get(k.task_id).reshape(-1)
        logits = tensordict.get(k.task_logits).float().reshape(task_id.numel(), -1)
        if logits.shape[-1] != self.num_tasks:
            raise ValueError(f"task logits have {logits.shape[-1]} classes but num_tasks={self.num_tasks}")
        ce = F.cross_entropy(logits, task_id, reduction="none")
        correct = (logits.argmax(-1) == task_id).float()
        ce_task, counts = task_means(ce, task_id, self.num_tasks)
        accuracy_task, _ = task_means(correct, task_id, self.num_tasks)
        present = counts > 0
        return TensorDict(
            {
                "loss_prototype": ce_task.sum(),
                "task_ce": ce.mean().detach(),
                "task_accuracy": correct.mean(),
                **per_task_metrics("task_ce", ce_task, present),
                **per_task_metrics("task_accuracy", accuracy_task, present),
            },
            batch_size=[],
        )

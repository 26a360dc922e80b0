"""The task oracle: the true task, instead of the prototype's belief, routes the decoder (a diagnostic).

MAE-ACT's decoder is routed by psi: the mixture weights of the expert queries (Eq. 12-13) and the argmax that
picks a task head (Eq. 14). When a multi-task policy fails a task, the oracle splits the two ways it can fail:
a wrong task identification (psi names another task, so another task's queries and head act), or actions that are
wrong even for the right task. ``maeact eval --task-oracle`` evaluates the same checkpoint with the routing
given the one-hot of the true task; the prototype still runs, and its own belief is what the report's accuracy
and confusion matrix count. It is an upper bound of what better task identification could give, never a
policy: the paper's policy sees no label at inference.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential

from maeact.keys import PROTOTYPE_PROBS, TASK_PROBS


class TaskOracle(TensorDictModuleBase):
    """Overwrites ``("task", "probs")`` with the one-hot of ``task`` and keeps psi's under
    ``("task", "prototype_probs")``. Reads and writes [B, N]."""

    def __init__(self, task: int) -> None:
        super().__init__()
        self.task = task
        self.in_keys = [TASK_PROBS]
        self.out_keys = [TASK_PROBS, PROTOTYPE_PROBS]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        probs = td.get(TASK_PROBS)
        told = torch.zeros_like(probs)
        told[..., self.task] = 1.0
        td.set(PROTOTYPE_PROBS, probs)
        td.set(TASK_PROBS, told)
        return td


def with_task_oracle(policy: TensorDictSequential, task: int) -> TensorDictSequential:
    """``policy`` with a :class:`TaskOracle` for task index ``task`` right after its prototype (the modules
    are shared, not copied). Raises a one-line ``ValueError`` for a policy whose decoder no task routes."""
    modules = list(policy.module)
    at = [i for i, m in enumerate(modules) if getattr(getattr(m, "module", None), "component", None) == "prototype"]
    readers = [m for m in modules[at[0] + 1 :] if TASK_PROBS in getattr(m, "in_keys", ())] if at else []
    if not readers:
        raise ValueError(
            "--task-oracle needs a policy whose decoder the task routes (expert queries or task heads); this one "
            "has none, so the oracle would change nothing"
        )
    num_tasks = modules[at[0]].module.num_tasks
    if not 0 <= task < num_tasks:
        raise ValueError(f"task oracle: task index {task} is not one of the policy's {num_tasks} tasks")
    return TensorDictSequential(*modules[: at[0] + 1], TaskOracle(task), *modules[at[0] + 1 :])

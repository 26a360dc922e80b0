"""KL of the CVAE posterior to the N(0, I) prior (Eq. 2), per task (Eq. 17)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torch import Tensor
from torchrl.objectives import LossModule

from maeact.losses.recon import per_task_metrics, task_means, task_metric_names


def kl_to_standard_normal(mu: Tensor, logvar: Tensor) -> Tensor:
    """KL(N(mu, exp(logvar)) || N(0, I)) of each sample, summed over the latent dims: [B, Z] -> [B]."""
    return kl_per_dim(mu, logvar).sum(-1)


def kl_per_dim(mu: Tensor, logvar: Tensor) -> Tensor:
    """KL(N(mu, exp(logvar)) || N(0, I)) of each sample and latent dim: [B, Z] -> [B, Z]."""
    mu, logvar = mu.float(), logvar.float()
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar)


def task_kl(mu: Tensor, logvar: Tensor, task_id: Tensor, num_tasks: int, free_bits: float = 0.0):
    """Per-task mean KL to N(0, I), summed over latent dims: ``([N] KL, [N] counts)``.

    With ``free_bits`` > 0 each dimension's task-mean KL counts as at least ``free_bits`` nats (Kingma et al.,
    2016): below that the prior exerts no pull, so a posterior collapsed onto N(0, I) by ACT's weight of 10
    can carry up to ``free_bits`` nats per dimension of information (e.g. which task), which a symKL between
    the tasks can then act on. ``free_bits=0`` is ACT's KL exactly.
    """
    per_dim, counts = task_means(kl_per_dim(mu, logvar), task_id, num_tasks)  # [N, Z]
    if free_bits > 0:
        per_dim = torch.where(counts[:, None] > 0, per_dim.clamp_min(free_bits), per_dim)
    return per_dim.sum(-1), counts


class KLLoss(LossModule):
    r"""ACT's KL regulariser of the posterior :math:`q_\phi(z \mid a, j_t)` (Eq. 2), per task (Eq. 17).

    .. math::

        \mathrm{KL}_b = \tfrac12 \sum_{d} \left(\mu_{bd}^2 + \sigma_{bd}^2 - 1 - \log\sigma_{bd}^2\right),
        \qquad
        \mathcal{L}_{kl} = \sum_{i \in \text{present}} \frac{1}{|S_i|} \sum_{b \in S_i} \mathrm{KL}_b

    With one task this is exactly ACT's term (summed over latent dims, mean over the batch).

    Keys read (rename with :meth:`set_keys`): ``("latent", "mu")`` [B, Z], ``("latent", "logvar")`` [B, Z],
    ``task_id`` [B].

    Keys written: ``loss_kl`` (scalar, with grad); detached metrics ``kl`` (mean over all samples) and
    ``kl_task<i>`` (NaN where task ``i`` is absent).

    Args:
        num_tasks: N, the number of tasks the ids index.
        free_bits: nats per latent dimension the prior does not penalise (``loss.kl_free_bits``; 0: ACT's).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from maeact.losses import KLLoss
        >>> td = TensorDict(
        ...     {("latent", "mu"): torch.tensor([[1.0], [0.0], [2.0]]),
        ...      ("latent", "logvar"): torch.zeros(3, 1),
        ...      "task_id": torch.tensor([0, 0, 1])},
        ...     batch_size=[3],
        ... )
        >>> out = KLLoss(num_tasks=2)(td)
        >>> out["kl_task0"].item(), out["kl_task1"].item(), out["loss_kl"].item()
        (0.25, 2.0, 2.25)
    """

    @dataclass
    class _AcceptedKeys:
        """Tensordict keys read by :class:`KLLoss`."""

        mu: NestedKey = ("latent", "mu")
        logvar: NestedKey = ("latent", "logvar")
        task_id: NestedKey = "task_id"

    default_keys = _AcceptedKeys
    tensor_keys: _AcceptedKeys

    def __init__(self, num_tasks: int, free_bits: float = 0.0) -> None:
        super().__init__()
        self.num_tasks = num_tasks
        self.free_bits = free_bits

    @property
    def in_keys(self) -> list[NestedKey]:
        k = self.tensor_keys
        return [k.mu, k.logvar, k.task_id]

    @property
    def out_keys(self) -> list[str]:
        return ["loss_kl", "kl", *task_metric_names(["kl"], self.num_tasks)]

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        k = self.tensor_keys
        task_id = tensordict.get(k.task_id).reshape(-1)
        mu = tensordict.get(k.mu).reshape(task_id.numel(), -1)
        logvar = tensordict.get(k.logvar).reshape(task_id.numel(), -1)
        kl = kl_to_standard_normal(mu, logvar)
        kl_task, counts = task_kl(mu, logvar, task_id, self.num_tasks, self.free_bits)
        return TensorDict(
            {
                "loss_kl": kl_task.sum(),
                "kl": kl.mean().detach(),
                **per_task_metrics("kl", kl_task, counts > 0),
            },
            batch_size=[],
        )

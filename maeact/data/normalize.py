"""Normalisation statistics: computed once from the training split, saved with the cache and in checkpoints.

qpos: pooled mean/std (the start pose is the same for every task). Actions: pooled (the reference) or per task
(``data.normalization``). Object state (state-only policies): every task's objects own their own slots, each
slot normalised with statistics over the episodes that own it and zero where a task has no such object
(DESIGN.md decision 9). Standard deviations are clipped to >= 1e-2 (REFERENCE.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

STD_MIN = 1e-2


def _mean_std(x: Tensor) -> tuple[Tensor, Tensor]:
    x = x.double()
    return x.mean(0).float(), x.std(0, unbiased=False).clamp_min(STD_MIN).float()


@dataclass
class NormStats:
    """Per-feature statistics. Action rows are per task ([N, 14]); with pooled normalisation they are equal."""

    qpos_mean: Tensor
    qpos_std: Tensor
    action_mean: Tensor
    action_std: Tensor
    env_state_mean: Tensor
    env_state_std: Tensor
    env_state_owned: Tensor
    """[N, S] bool: which object slots each task owns."""
    pooled_actions: bool = True
    presence_flags: bool = False
    """Append one 0/1 flag per object-slot group (each task's objects) to the normalised object state: a
    missing object is zero after normalisation, which alone also reads as "at its mean pose"."""

    @classmethod
    def compute(
        cls,
        qpos: list[Tensor],
        action: list[Tensor],
        env_state: list[Tensor],
        owned: Tensor,
        *,
        pooled_actions: bool = True,
    ) -> NormStats:
        """From per-task training rows: qpos [n_i, 14], action [n_i, 14], env_state [n_i, S]."""
        qpos_mean, qpos_std = _mean_std(torch.cat(qpos))
        if pooled_actions:
            m, s = _mean_std(torch.cat(action))
            action_mean, action_std = m.expand(len(action), -1).clone(), s.expand(len(action), -1).clone()
        else:
            per_task = [_mean_std(a) for a in action]
            action_mean = torch.stack([m for m, _ in per_task])
            action_std = torch.stack([s for _, s in per_task])
        n_slots = owned.shape[1]
        es_mean, es_std = torch.zeros(n_slots), torch.ones(n_slots)
        for j in range(n_slots):
            rows = [e[:, j] for e, own in zip(env_state, owned[:, j], strict=True) if own]
            if rows:
                m, s = _mean_std(torch.cat(rows)[:, None])
                es_mean[j], es_std[j] = m[0], s[0]
        return cls(qpos_mean, qpos_std, action_mean, action_std, es_mean, es_std, owned.bool(), pooled_actions)

    # -- apply -------------------------------------------------------------------------------------------------
    def normalize_qpos(self, qpos: Tensor) -> Tensor:
        return (qpos - self.qpos_mean.to(qpos)) / self.qpos_std.to(qpos)

    def normalize_env_state(self, env_state: Tensor, task_id: Tensor) -> Tensor:
        """Normalise every owned slot; zero the slots the sample's task does not own; [..., S] (+ G flags)."""
        owned = self.env_state_owned.to(env_state.device)
        mask = owned[task_id].to(env_state.dtype)
        out = (env_state - self.env_state_mean.to(env_state)) / self.env_state_std.to(env_state) * mask
        if not self.presence_flags:
            return out
        # one flag per slot group; every task owns its own objects, so the groups are the tasks that have any
        has_objects = owned.any(-1)
        flags = torch.nn.functional.one_hot(task_id.long(), owned.shape[0])[..., has_objects]
        return torch.cat([out, flags.to(out.dtype)], dim=-1)

    def normalize_action(self, action: Tensor, task_id: Tensor) -> Tensor:
        """action [B, ..., 14] with the statistics of each sample's task."""
        mean, std = self._action_stats(action, task_id)
        return (action - mean) / std

    def unnormalize_action(self, action: Tensor, task_id: Tensor) -> Tensor:
        mean, std = self._action_stats(action, task_id)
        return action * std + mean

    def _action_stats(self, action: Tensor, task_id: Tensor) -> tuple[Tensor, Tensor]:
        shape = (-1,) + (1,) * (action.dim() - 2) + (action.shape[-1],)
        mean = self.action_mean.to(action)[task_id].reshape(shape)
        std = self.action_std.to(action)[task_id].reshape(shape)
        return mean, std

    # -- persistence -------------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {k: (v.clone() if isinstance(v, Tensor) else v) for k, v in self.__dict__.items()}

    @classmethod
    def from_state_dict(cls, state: dict) -> NormStats:
        return cls(**state)

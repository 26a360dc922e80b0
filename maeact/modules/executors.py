"""Run a chunking policy in a batch of envs: play whole chunks, or ensemble overlapping chunks (ACT's evaluation).

Both wrappers are TensorDict modules that read the observation, write ``"action"`` [B, A] and keep their state
(past chunks) in preallocated tensors, per env. They differ from torchrl's ``MultiStepActorWrapper``, which keeps
its cache in the tensordict, in two ways that matter here: the temporal ensemble needs a window of C past chunks
(a ring buffer), and the wrapped policy is called with the observation keys only, so a training key left in the
rollout tensordict (an env ``"action"``, a ``"task_id"``) can never reach it. An env's state is reset when
``"is_init"`` (torchrl's ``InitTracker``) is True for it, or for all envs by :meth:`reset`.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import Tensor

from maeact.modules.config import ACT_ENSEMBLE_K


def observation_keys(policy: TensorDictModuleBase) -> list[NestedKey]:
    """The policy's inputs under ``"observation"``: what it may read at inference."""
    return [key for key in policy.in_keys if isinstance(key, tuple) and key[0] == "observation"]


class _Executor(TensorDictModuleBase):
    """Shared plumbing: per-env reset mask, policy query on a subset of envs, unbatched tensordicts."""

    def __init__(
        self,
        policy: TensorDictModuleBase,
        *,
        in_keys: list[NestedKey] | None = None,
        pred_key: NestedKey = "action_pred",
        action_key: NestedKey = "action",
        init_key: NestedKey = "is_init",
    ) -> None:
        super().__init__()
        self.policy = policy
        self.obs_keys = list(in_keys) if in_keys is not None else observation_keys(policy)
        self.pred_key = pred_key
        self.action_key = action_key
        self.init_key = init_key
        self.in_keys = [*self.obs_keys, init_key]
        self.out_keys = [action_key]
        self._started: Tensor | None = None  # [B] bool: env has state since its last reset
        self._allocated = False  # state tensors exist for the current batch

    def reset(self) -> None:
        """Forget every env's past chunks; the next call queries the policy for all envs."""
        self._started = None

    def queries_next(self) -> bool:
        """Whether the next call queries the policy for some env, so reads the observation (an env flagged
        ``"is_init"`` then queries regardless). Between queries a caller may leave the observation out."""
        return True

    def _reset_mask(self, td: TensorDictBase) -> Tensor:
        """[B] bool: envs whose state starts afresh at this step."""
        batch = td.batch_size[0]
        if self._started is None or self._started.shape[0] != batch:
            device = td.get(self.obs_keys[0]).device
            self._started = torch.zeros(batch, dtype=torch.bool, device=device)
            self._allocated = False
        fresh = ~self._started
        is_init = td.get(self.init_key, None)
        if is_init is not None:
            fresh = fresh | is_init.reshape(batch).to(fresh.device)
        self._started.fill_(True)
        return fresh

    @torch.no_grad()
    def _query(self, td: TensorDictBase, envs: Tensor | None = None) -> Tensor:
        """Chunks [b, C, A] predicted for ``envs`` (a [B] bool mask; None = all envs)."""
        obs = td.select(*self.obs_keys)
        if envs is not None:
            obs = obs[envs]
        return self.policy(obs).get(self.pred_key)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        td = tensordict.unsqueeze(0) if tensordict.batch_dims == 0 else tensordict
        if td.batch_dims != 1:
            raise ValueError(f"executors expect a [B] batch of envs, got batch_size {tuple(td.batch_size)}")
        action = self._step(td)
        if tensordict.batch_dims == 0:
            action = action.squeeze(0)
        tensordict.set(self.action_key, action)
        return tensordict

    def _step(self, td: TensorDictBase) -> Tensor:
        raise NotImplementedError


class ChunkExecutor(_Executor):
    """Query the policy every ``execute_steps`` steps per env and play the chunk in between (ACT without TE).

    ``execute_steps`` defaults to the chunk length C. Reads the policy's observation keys and ``"is_init"``;
    writes ``"action"`` [B, A]. Put the policy in eval mode first (dropout off).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from maeact.modules import ChunkExecutor, ModelConfig, build_policy
        >>> cfg = ModelConfig(observation="state", env_state_dim=7, hidden_dim=32, ff_dim=64, chunk_size=10)
        >>> executor = ChunkExecutor(build_policy(cfg).eval())
        >>> obs = {"qpos": torch.zeros(3, 14), "env_state": torch.zeros(3, 7)}
        >>> td = TensorDict({"observation": obs, "is_init": torch.ones(3, 1, dtype=torch.bool)}, [3])
        >>> executor(td)["action"].shape
        torch.Size([3, 14])
    """

    def __init__(self, policy: TensorDictModuleBase, execute_steps: int | None = None, **keys: NestedKey) -> None:
        super().__init__(policy, **keys)
        if execute_steps is not None and execute_steps < 1:
            raise ValueError(f"execute_steps must be a positive integer, got {execute_steps}")
        self.execute_steps = execute_steps
        self.chunk: Tensor | None = None  # [B, C, A] the chunk being played
        self.step: Tensor | None = None  # [B] index of the next action to play

    def _step(self, td: TensorDictBase) -> Tensor:
        fresh = self._reset_mask(td)
        if not self._allocated:
            pred = self._query(td)
            self._allocate(pred)
            self.chunk.copy_(pred)
            self.step.zero_()
        else:
            need = fresh | self._played_out()
            if need.any():
                self.chunk[need] = self._query(td, None if need.all() else need).to(self.chunk.dtype)
                self.step[need] = 0
        batch = torch.arange(self.chunk.shape[0], device=self.chunk.device)
        action = self.chunk[batch, self.step]
        self.step += 1
        return action

    def queries_next(self) -> bool:
        if self._started is None or not self._allocated:
            return True
        return bool(self._played_out().any())

    def _played_out(self) -> Tensor:
        """[B] bool: envs whose chunk has had its ``execute_steps`` played (the one rule for a next query)."""
        return self.step >= self._interval

    def _allocate(self, pred: Tensor) -> None:
        chunk = pred.shape[1]
        self._interval = self.execute_steps if self.execute_steps is not None else chunk
        if self._interval > chunk:
            raise ValueError(f"execute_steps ({self._interval}) exceeds the policy's chunk length ({chunk})")
        self.chunk = torch.empty_like(pred)
        self.step = torch.zeros(pred.shape[0], dtype=torch.long, device=pred.device)
        self._allocated = True


class TemporalEnsemble(_Executor):
    """Query every step; play the weighted average of all predictions made for this step (ACT's TE).

    At step t of an env, the predictions for t come from the last min(t + 1, C) queries; prediction i (i = 0 the
    OLDEST) gets weight w_i = exp(-k i), normalised to sum 1, k = ``ACT_ENSEMBLE_K`` (0.01) by default; k < 0
    favours the newest predictions (k -> -inf plays the latest chunk's first action: receding horizon). Chunks
    live in a ring buffer [B, C, C, A] indexed by (query step mod C, offset in the chunk). Reads the policy's
    observation keys and ``"is_init"``; writes ``"action"`` [B, A]. Put the policy in eval mode first (dropout
    off).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from maeact.modules import ModelConfig, TemporalEnsemble, build_policy
        >>> cfg = ModelConfig(observation="state", env_state_dim=7, hidden_dim=32, ff_dim=64, chunk_size=10)
        >>> executor = TemporalEnsemble(build_policy(cfg).eval(), k=0.01)
        >>> obs = {"qpos": torch.zeros(3, 14), "env_state": torch.zeros(3, 7)}
        >>> for t in range(3):  # env 1 restarts at t = 2
        ...     is_init = torch.tensor([[t == 0], [t in (0, 2)], [t == 0]])
        ...     action = executor(TensorDict({"observation": obs, "is_init": is_init}, [3]))["action"]
        >>> action.shape, executor.t.tolist()
        (torch.Size([3, 14]), [3, 1, 3])
    """

    def __init__(self, policy: TensorDictModuleBase, k: float = ACT_ENSEMBLE_K, **keys: NestedKey) -> None:
        super().__init__(policy, **keys)
        if not math.isfinite(k):
            raise ValueError(f"k must be a finite number, got {k}")
        self.k = k
        self.buffer: Tensor | None = None  # [B, C slots, C offsets, A]
        self.t: Tensor | None = None  # [B] steps since the env's reset

    def _step(self, td: TensorDictBase) -> Tensor:
        fresh = self._reset_mask(td)
        pred = self._query(td)
        if not self._allocated:
            batch, chunk = pred.shape[:2]
            self.buffer = pred.new_zeros(batch, chunk, *pred.shape[1:])
            self.t = torch.zeros(batch, dtype=torch.long, device=pred.device)
            self._allocated = True
        batch, chunk = self.buffer.shape[:2]
        self.t.masked_fill_(fresh, 0)
        envs = torch.arange(batch, device=pred.device)
        self.buffer[envs, self.t % chunk] = pred.to(self.buffer.dtype)
        age = torch.arange(chunk, device=pred.device)  # a query made `age` steps ago predicted t at offset `age`
        slots = (self.t[:, None] - age) % chunk
        candidates = self.buffer[envs[:, None], slots, age]  # [B, C, A]
        count = (self.t + 1).clamp(max=chunk)[:, None]  # predictions available for t
        rank = count - 1 - age  # 0 for the oldest prediction
        exponent = -self.k * rank.to(pred.dtype)
        if self.k < 0:  # the newest prediction's exponent is the largest: shift it to 0 (no overflow)
            exponent = exponent + self.k * (count - 1).to(pred.dtype)
        weights = torch.where(age < count, torch.exp(exponent), 0.0)
        weights = weights / weights.sum(dim=1, keepdim=True)
        self.t += 1
        return (weights.unsqueeze(-1) * candidates).sum(dim=1)

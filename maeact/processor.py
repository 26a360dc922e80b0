"""The policy processor: every raw <-> policy conversion, in one object saved in the checkpoint.

LeRobot's pre/post-processor idea, done the TensorDict way. Built from the training statistics and the recipe
when training starts, restored from the checkpoint at deployment, it owns

* qpos normalisation (pooled statistics, or the task's own: ``data.qpos_normalization``),
* the object-state slot layout of state-only policies (one slot group per object kind, shared by the tasks
  that have the object, normalised per slot over the episodes that own it, zero where a task has no such
  object, optional presence flags, one per kind: ``data.presence_flags``),
* action normalisation and un-normalisation (pooled or per task: ``data.normalization``),
* image resize to the training size, and the render settings of the training data (cameras, size, shadows), so
  a checkpoint alone says how to render the scene its policy was trained on.

Training (:meth:`PolicyProcessor.training_batch`) picks per-task statistics by the sample's label; deployment
(:meth:`PolicyProcessor.observation`, :meth:`PolicyProcessor.action`) by the task the policy believes it runs
(its prototype's argmax), never by a label. Nothing else in the package normalises.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from torch import Tensor

from maeact.data.normalize import NormStats
from maeact.envs.render import DEFAULT_MULTISAMPLE, RenderSettings
from maeact.envs.tasks import POSE_DIM, get_task, object_kinds

DEFAULT_RENDER = {"image_size": [480, 640], "shadows": True, "multisample": DEFAULT_MULTISAMPLE}
"""How a task the training data did not describe is rendered: the reference's size, shadows on, the scene's 4x
multisampling (also what a task's settings from before the multisample setting existed mean)."""


def object_slots(tasks: list[str]) -> tuple[list[Tensor], Tensor]:
    """Where each task's ``env_state`` goes in the slot layout, and the [N, S] ownership mask.

    One slot group of 7 per object KIND, shared by every task that has that object (docs/design.md, D9): the
    cube of transfer_cube and of transfer_cube_mirror is one slot, so a policy must tell those tasks apart from
    where the cube is, not from which slot is filled. Two different objects never share a slot.
    """
    kinds = object_kinds(tasks)
    index = []
    for task in tasks:
        groups = [kinds.index(obj) for obj in get_task(task).objects]
        index.append(torch.cat([torch.arange(g * POSE_DIM, (g + 1) * POSE_DIM) for g in groups]).long()
                     if groups else torch.zeros(0, dtype=torch.long))  # fmt: skip
    owned = torch.zeros(len(tasks), POSE_DIM * len(kinds), dtype=torch.bool)
    for i, idx in enumerate(index):
        owned[i, idx] = True
    return index, owned


def resize_images(x: Tensor, size: tuple[int, int]) -> Tensor:
    """(N, 3, H, W) uint8 -> (N, 3, h, w) uint8, area-averaged: the one resize of the cache and of deployment."""
    return F.interpolate(x.float(), size=tuple(size), mode="area").round().clamp(0, 255).to(torch.uint8)


@dataclass
class PolicyProcessor:
    """Raw <-> policy conversions of one trained policy (see the module docstring)."""

    stats: NormStats
    tasks: list[str]
    observation: str = "state"
    """``state`` (qpos + object state tokens) or ``images``."""
    cameras: list[str] = field(default_factory=list)
    image_size: list[int] | None = None
    """[H, W] the policy sees (null: the rendered size)."""
    presence_flags: bool = False
    render: dict[str, dict] = field(default_factory=dict)
    """task -> ``{"image_size": [H, W], "shadows": bool, "multisample": int}`` of the training data's rendering."""

    @cached_property
    def _slots(self) -> tuple[list[Tensor], Tensor]:
        """The slot layout of the training tasks, computed once (deployment reads it every step)."""
        return object_slots(self.tasks)

    @property
    def needs_belief(self) -> bool:
        """True when the policy's input depends on the task it believes it runs (per-task qpos statistics)."""
        return not self.stats.pooled_qpos and len(self.tasks) > 1

    # -- arithmetic --------------------------------------------------------------------------------------------
    def normalize_qpos(self, qpos: Tensor, task: Tensor) -> Tensor:
        mean, std = self._rows(self.stats.qpos_mean, self.stats.qpos_std, qpos, task)
        return (qpos - mean) / std

    def normalize_action(self, action: Tensor, task: Tensor) -> Tensor:
        """action [B, ..., 14] with the statistics of each sample's task."""
        mean, std = self._rows(self.stats.action_mean, self.stats.action_std, action, task)
        return (action - mean) / std

    def unnormalize_action(self, action: Tensor, task: Tensor) -> Tensor:
        mean, std = self._rows(self.stats.action_mean, self.stats.action_std, action, task)
        return action * std + mean

    def normalize_env_state(self, env_state: Tensor, task: Tensor) -> Tensor:
        """[..., S] in the slot layout -> normalised owned slots, zero elsewhere (+ one flag per slot group)."""
        owned = self.stats.env_state_owned.to(env_state.device)
        mask = owned[task].to(env_state.dtype)
        out = (env_state - self.stats.env_state_mean.to(env_state)) / self.stats.env_state_std.to(env_state) * mask
        if not self.presence_flags:
            return out
        flags = owned[task][..., ::POSE_DIM]  # one per object kind: does the sample's task have this object?
        return torch.cat([out, flags.to(out.dtype)], dim=-1)

    @staticmethod
    def _rows(mean: Tensor, std: Tensor, x: Tensor, task: Tensor) -> tuple[Tensor, Tensor]:
        task = torch.as_tensor(task, device=x.device)
        shape = (*task.shape, *(1,) * (x.dim() - task.dim() - 1), x.shape[-1])
        return mean.to(x)[task].reshape(shape), std.to(x)[task].reshape(shape)

    # -- training ----------------------------------------------------------------------------------------------
    def training_batch(self, raw: TensorDictBase) -> TensorDict:
        """Dataset cache rows -> policy inputs and targets (statistics chosen by each sample's label)."""
        task_id = raw["task_id"]
        obs: dict = {"qpos": self.normalize_qpos(raw["qpos"], task_id)}
        if self.observation == "images":
            obs["images"] = raw["images"]
        else:
            obs["env_state"] = self.normalize_env_state(raw["env_state"], task_id)
            obs["env_state_start"] = self.normalize_env_state(raw["env_state_start"], task_id)
        return TensorDict(
            {
                "observation": obs,
                "action": self.normalize_action(raw["action"], task_id),
                "action_is_pad": raw["action_is_pad"],
                "task_id": task_id,
            },
            batch_size=raw.batch_size,
        )

    # -- deployment --------------------------------------------------------------------------------------------
    def observation_for(
        self, env_obs: TensorDictBase, env_task: str, belief: int = 0, start_state: Tensor | None = None
    ) -> TensorDict:
        """[1]-batched policy observation from an (unbatched) env observation of task ``env_task``.

        ``belief`` is the task whose statistics normalise qpos when they are per task (the policy's own
        belief; see :attr:`needs_belief`). ``env_task`` only says where the env's objects go in the slot layout
        (the simulator's object state has no slots): the policy never sees it as a label. ``start_state`` is the
        env's object state at the episode's first step (None: this observation is the first).
        """
        task = torch.tensor(belief)
        out: dict = {"qpos": self.normalize_qpos(env_obs["qpos"].float(), task)}
        if self.observation == "images":
            out["images"] = {c: self._image(env_obs["images", c]) for c in self.cameras}
        else:
            index = self._task_index(env_task)
            current = env_obs["env_state"]
            out["env_state"] = self._object_state(current, index)
            out["env_state_start"] = self._object_state(current if start_state is None else start_state, index)
        return TensorDict({"observation": out}, batch_size=[]).unsqueeze(0)

    def observations_for(
        self,
        env_obs: list[TensorDictBase],
        env_task: str,
        beliefs: list[int],
        start_states: list[Tensor | None],
        device: torch.device | str = "cpu",
    ) -> TensorDict:
        """[n]-batched policy observations of n (unbatched) env observations of one task, row i normalised with
        ``beliefs[i]``'s statistics: what :meth:`observation_for` makes of each, row for row the same values,
        but stacked once, moved to ``device`` once and resized and normalised there as one batch (a lockstep
        group's step is one processor call, not n)."""
        task = torch.tensor(beliefs, device=device)
        qpos = torch.stack([o["qpos"] for o in env_obs]).to(device).float()
        out: dict = {"qpos": self.normalize_qpos(qpos, task)}
        if self.observation == "images":
            out["images"] = {c: self._images(torch.stack([o["images", c] for o in env_obs]).to(device))
                             for c in self.cameras}  # fmt: skip
        else:
            index = self._task_index(env_task)
            current = torch.stack([o["env_state"] for o in env_obs])
            starts = torch.stack([c if s is None else s for c, s in zip(current, start_states, strict=True)])
            out["env_state"] = self._object_states(current.to(device), index)
            out["env_state_start"] = self._object_states(starts.to(device), index)
        return TensorDict({"observation": out}, batch_size=[len(env_obs)], device=device)

    def _task_index(self, env_task: str) -> int:
        if env_task not in self.tasks:
            raise ValueError(
                f"a state-only policy trained on {self.tasks} cannot run {env_task!r}: its object slots exist "
                "only for the training tasks"
            )
        return self.tasks.index(env_task)

    def _object_states(self, env_state: Tensor, task_index: int) -> Tensor:
        """[n, s] object states of a training task -> [n, S] slots in the layout, normalised."""
        slots, owned = self._slots
        state = torch.zeros(env_state.shape[0], owned.shape[1], device=env_state.device)
        state[:, slots[task_index].to(env_state.device)] = env_state.float()
        task = torch.full((env_state.shape[0],), task_index, device=env_state.device)
        return self.normalize_env_state(state, task)

    def _object_state(self, env_state: Tensor, task_index: int) -> Tensor:
        """The simulator's object state of a training task -> its slots in the layout, normalised."""
        slots, owned = self._slots
        state = torch.zeros(owned.shape[1])
        state[slots[task_index]] = env_state.float()
        return self.normalize_env_state(state, torch.tensor(task_index))

    def action(self, action: Tensor, belief: int) -> Tensor:
        """Policy actions [B, ..., 14] -> raw joint targets, with the believed task's statistics."""
        return self.unnormalize_action(action, torch.full((action.shape[0],), belief, device=action.device))

    def render_settings(self, task: str) -> RenderSettings:
        """How the training data of ``task`` was rendered (the reference's way for an unseen task)."""
        settings = {**DEFAULT_RENDER, **self.render.get(task, {})}
        height, width = settings["image_size"]
        return RenderSettings((int(height), int(width)), bool(settings["shadows"]), int(settings["multisample"]))

    def _image(self, frame: Tensor) -> Tensor:
        return self._images(frame[None])[0]

    def _images(self, frames: Tensor) -> Tensor:
        """(N, 3, H, W) rendered frames -> the policy's input size (one resize for the batch)."""
        if self.image_size is None or tuple(frames.shape[-2:]) == tuple(self.image_size):
            return frames
        return resize_images(frames, tuple(self.image_size))

    # -- persistence -------------------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "stats": self.stats.state_dict(),
            "tasks": list(self.tasks),
            "observation": self.observation,
            "cameras": list(self.cameras),
            "image_size": None if self.image_size is None else list(self.image_size),
            "presence_flags": self.presence_flags,
            "render": {t: dict(r) for t, r in self.render.items()},
        }

    @classmethod
    def from_state_dict(cls, state: dict) -> PolicyProcessor:
        return cls(**{**state, "stats": NormStats.from_state_dict(state["stats"])})

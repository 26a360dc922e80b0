"""A trained policy on the robot (or the sim): raw env observations in, raw joint targets out.

Normalisation lives here and nowhere else at run time: qpos with the training statistics, the env's object
state placed into its task's own slots (the state-only layout) and normalised per slot, images passed as uint8
(resized like the dataset when the render size differs). Actions are un-normalised with the statistics of the
task the policy itself believes it runs (argmax psi) when statistics are per task. The policy never sees a task
label.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase

from maeact.config import RecipeConfig
from maeact.data.dataset import object_slots, resize_images
from maeact.data.normalize import NormStats
from maeact.modules.executors import ChunkExecutor, TemporalEnsemble


class PolicyTap(TensorDictModuleBase):
    """Forwards to the policy and keeps its last outputs (predicted chunk, task probabilities) for logging."""

    def __init__(self, policy: TensorDictModuleBase):
        super().__init__()
        self.policy = policy
        self.in_keys = list(policy.in_keys)
        self.out_keys = list(policy.out_keys)
        self.last: TensorDictBase | None = None

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        out = self.policy(td)
        keep = [k for k in ("action_pred", ("task", "probs")) if k in out.keys(include_nested=True)]
        self.last = out.select(*keep).clone()
        return out


class DeployedPolicy:
    """Executes a checkpointed policy in one env of task `env_task` (batch of 1 env).

    Args:
        policy, recipe, stats: from `maeact.checkpoint.load_policy`.
        env_task: the task of the env it runs in (sets where its objects go in the state vector only).
        temporal_ensemble: ACT's temporal ensemble (query every step) instead of chunk-by-chunk execution.
    """

    def __init__(self, policy, recipe: RecipeConfig, stats: NormStats, env_task: str, *, temporal_ensemble: bool):
        self.recipe, self.stats = recipe, stats
        self.tap = PolicyTap(policy)
        self.executor = TemporalEnsemble(self.tap) if temporal_ensemble else ChunkExecutor(self.tap)
        self.observation = recipe.model.observation
        self.cameras = list(recipe.model.cameras)
        self.image_size = tuple(recipe.data.image_size) if recipe.data.image_size else None
        tasks = list(recipe.data.tasks)
        slots, owned = object_slots(tasks)
        self._task = tasks.index(env_task) if env_task in tasks else None
        self._slot = slots[self._task] if self._task is not None else None
        self._state_dim = owned.shape[1]
        self.device = next(policy.parameters()).device

    def reset(self) -> None:
        self.executor.reset()

    def policy_input(self, env_td: TensorDictBase) -> TensorDict:
        """[1]-batched, normalised policy observation from an (unbatched) env tensordict."""
        obs = env_td["observation"]
        out = {"qpos": self.stats.normalize_qpos(obs["qpos"].float())}
        if self.observation == "images":
            out["images"] = {c: self._image(obs["images", c]) for c in self.cameras}
        else:
            if self._slot is None:
                raise ValueError("a state-only policy can only run tasks it was trained on")
            state = torch.zeros(self._state_dim)
            state[self._slot] = obs["env_state"].float()
            out["env_state"] = self.stats.normalize_env_state(state, torch.tensor(self._task))
        return TensorDict({"observation": out}, batch_size=[]).unsqueeze(0).to(self.device)

    def _image(self, frame: torch.Tensor) -> torch.Tensor:
        if self.image_size is None or tuple(frame.shape[-2:]) == self.image_size:
            return frame
        return resize_images(frame[None], self.image_size)[0]

    @torch.no_grad()
    def act(self, env_td: TensorDictBase, *, first: bool) -> torch.Tensor:
        """Raw 14-D joint targets for the current observation."""
        td = self.policy_input(env_td)
        td["is_init"] = torch.tensor([[first]], device=self.device)
        action = self.executor(td)["action"]  # [1, 14] normalised
        task = self.believed_task()
        raw = self.stats.unnormalize_action(action, torch.tensor([task], device=action.device))
        return raw[0].cpu()

    def believed_task(self) -> int:
        """argmax psi of the last query (0 without a prototype)."""
        last = self.tap.last
        if last is None or ("task", "probs") not in last.keys(include_nested=True):
            return 0
        return int(last["task", "probs"][0].argmax())

    def task_probs(self) -> torch.Tensor | None:
        last = self.tap.last
        if last is None or ("task", "probs") not in last.keys(include_nested=True):
            return None
        return last["task", "probs"][0].cpu()

    def action_chunk(self) -> torch.Tensor | None:
        """The last predicted chunk, un-normalised: [C, 14]."""
        last = self.tap.last
        if last is None:
            return None
        chunk = last["action_pred"]
        return self.stats.unnormalize_action(chunk, torch.tensor([self.believed_task()], device=chunk.device))[0].cpu()

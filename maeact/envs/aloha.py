"""`AlohaEnv`: the joint-position ALOHA simulation as a TorchRL environment."""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
import torch
from dm_control.rl.control import PhysicsError
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from maeact.envs.render import DEFAULT_MULTISAMPLE
from maeact.envs.robot import ACTION_DIM
from maeact.envs.sim import Sim
from maeact.envs.tasks import TaskSpec, get_task

log = logging.getLogger(__name__)

INIT_ENV_STATE_KEY = "init_env_state"
"""Optional reset input: object poses to start from (else they are drawn from the env's own generator)."""
RENDER_KEY = "render"
"""Optional step input: False leaves the images out of the next observation (a chunk executor between its
queries reads none, and rendering is most of an image rollout's step); absent or True: rendered."""


class AlohaEnv(EnvBase):
    """Bimanual ViperX task with 14-D absolute joint-position actions (grippers normalised, 1 = open).

    Writes ``("observation", "qpos" | "qvel" | "env_state")``, ``("observation", "images", <cam>)``
    ([3, H, W] uint8, only the cameras asked for), ``"reward"`` (the stage 0-4 reached this step) and
    ``"success"`` (reward 4 reached at some step of this episode). Episodes truncate after `max_steps`.
    Object placement is drawn from a ``numpy.random.Generator`` owned by the env (`set_seed`), or given
    per reset with ``"init_env_state"`` in the reset tensordict. A step with ``"render"`` False renders no
    image into its next observation (the observation then lacks ``"images"``).

    Args:
        task: task name or spec (see `maeact.envs.TASKS`).
        cameras: cameras to render; empty for state-only observations (fastest).
        image_size: (height, width) of every image.
        shadows: render shadows (~3x slower in software GL).
        multisample: samples per pixel (0: none, ~2x faster at 120x160; render as the training data was).
        max_steps: episode length; defaults to the task's (400).
        seed: seed of the object-placement generator.

    Examples:
        >>> from torchrl.envs.utils import check_env_specs
        >>> env = AlohaEnv("transfer_cube", cameras=["top"], image_size=(48, 64), max_steps=5, seed=0)
        >>> check_env_specs(env)
        >>> env.rollout(3)["next", "reward"].shape
        torch.Size([3, 1])
    """

    def __init__(
        self,
        task: str | TaskSpec = "transfer_cube",
        *,
        cameras: Sequence[str] = ("top",),
        image_size: tuple[int, int] = (480, 640),
        shadows: bool = True,
        multisample: int = DEFAULT_MULTISAMPLE,
        max_steps: int | None = None,
        seed: int | None = None,
        device: str | torch.device = "cpu",
    ):
        super().__init__(device=device, batch_size=torch.Size([]))
        self.task = get_task(task) if isinstance(task, str) else task
        self.sim = Sim(self.task, cameras=cameras, image_size=image_size, shadows=shadows, multisample=multisample)
        self.max_steps = int(max_steps or self.task.episode_len)
        self.rng = np.random.default_rng(seed)
        self._t = 0
        self._success = False
        self._make_specs()

    def _make_specs(self) -> None:
        h, w = self.sim.image_size
        images = Composite({cam: Bounded(0, 255, shape=(3, h, w), dtype=torch.uint8) for cam in self.sim.cameras})
        obs = {
            "qpos": Unbounded(shape=(ACTION_DIM,), dtype=torch.float32),
            "qvel": Unbounded(shape=(ACTION_DIM,), dtype=torch.float32),
            "env_state": Unbounded(shape=(self.task.env_state_dim,), dtype=torch.float32),
        }
        if self.sim.cameras:
            obs["images"] = images
        self.observation_spec = Composite(
            observation=Composite(obs),
            success=Binary(n=1, shape=(1,), dtype=torch.bool),
        )
        low, high = self.sim.joint_low, self.sim.joint_high
        self.action_spec = Bounded(
            torch.as_tensor(low), torch.as_tensor(high), shape=(ACTION_DIM,), dtype=torch.float32
        )
        self.reward_spec = Unbounded(shape=(1,), dtype=torch.float32)
        flag = Binary(n=1, shape=(1,), dtype=torch.bool)
        self.done_spec = Composite(done=flag.clone(), terminated=flag.clone(), truncated=flag.clone())

    # -- TorchRL API ------------------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        if tensordict is not None and INIT_ENV_STATE_KEY in tensordict.keys():  # noqa: SIM118 (TensorDict)
            env_state = tensordict[INIT_ENV_STATE_KEY].detach().cpu().numpy().astype(np.float64)
        else:
            env_state = self.task.sample_objects(self.rng)
        obs = self.sim.reset(env_state)
        self._t, self._success = 0, False
        out = self._pack(obs)
        out["success"] = torch.zeros(1, dtype=torch.bool)
        out["done"] = torch.zeros(1, dtype=torch.bool)
        out["terminated"] = torch.zeros(1, dtype=torch.bool)
        out["truncated"] = torch.zeros(1, dtype=torch.bool)
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"].detach().cpu().numpy()
        render = bool(tensordict.get(RENDER_KEY, True))
        try:
            obs, reward = self.sim.step(action, render=render)
            terminated = False
        except PhysicsError as e:
            # A wild command made the simulation diverge: end the episode (reward 0) instead of the process.
            log.warning("%s: physics diverged at step %d (%s); episode terminated", self.task.name, self._t, e)
            obs, reward, terminated = self.sim.observe(render=render), 0, True
        self._t += 1
        self._success = self._success or reward >= self.task.max_reward
        truncated = self._t >= self.max_steps
        out = self._pack(obs)
        out["reward"] = torch.tensor([float(reward)])
        out["success"] = torch.tensor([self._success])
        out["done"] = torch.tensor([truncated or terminated])
        out["terminated"] = torch.tensor([terminated])
        out["truncated"] = torch.tensor([truncated])
        return out

    def _pack(self, obs: dict) -> TensorDict:
        observation = {
            "qpos": torch.from_numpy(obs["qpos"]),
            "qvel": torch.from_numpy(obs["qvel"]),
            "env_state": torch.from_numpy(obs["env_state"]),
        }
        if "images" in obs:
            observation["images"] = {
                cam: torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1)))
                for cam, img in obs["images"].items()
            }
        return TensorDict({"observation": observation}, batch_size=[])

"""One evaluation episode: the job that names it, the worker that runs it, the result it yields.

Episode i of seed group s starts from the object poses drawn with seed ``s + i``, so a rerun gives the same
episodes. Each worker process holds one :class:`RolloutWorker` (its policy and envs, loaded once) and runs whole
episodes: alone at batch 1 here, or G at a time in lockstep (`maeact.evaluation.lockstep`). Batching several
envs through one network changes floating-point results with the batch size, and 400 steps of contact-rich
physics amplify that, so the group size G is part of the protocol and groups are fixed before any worker sees
them (`maeact.evaluation.plan`): results are identical for any number of workers.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from maeact.envs.render import DEFAULT_MULTISAMPLE
from maeact.envs.tasks import get_task
from maeact.modules.config import ACT_ENSEMBLE_K

if TYPE_CHECKING:
    from tensordict import TensorDictBase

EVAL_SEED_BASE = 100_000
"""Reported evaluation seeds (100000, 200000, ...): far from the collection seeds (0, 1, 2, ...), so no start
pose is a training one."""
SELECTION_SEED_BASE = 50_000
"""Selection seeds (50000, 150000, ...) of the training-time rollouts that pick ``best_success.pt``: disjoint
from the reported ones (< 50000 episodes per seed), so a checkpoint is never chosen on the episodes it is
reported on."""
SEED_STRIDE = 100_000


def eval_seeds(n: int, base: int = EVAL_SEED_BASE) -> list[int]:
    """The first seed of each of ``n`` seed groups; episode i of group s starts from seed ``s + i``."""
    return [base + SEED_STRIDE * j for j in range(n)]


def start_objects(task: str, seed: int, episode: int) -> np.ndarray:
    """Episode ``episode`` of seed group ``seed``'s initial object poses (``env_state``): the one draw every
    evaluation rollout, and every diagnostic that needs an episode's start, makes."""
    return get_task(task).sample_objects(np.random.default_rng(seed + episode))


def reached_goal(task: str, max_reward: int) -> bool:
    """Success: the episode reached its task's top reward stage (the registry's ``max_reward``)."""
    return max_reward >= get_task(task).max_reward


def episode_success(episode: Mapping) -> bool:
    """Success of one episode of an ``eval.json`` (its ``task`` and ``max_reward``): the rule of
    :attr:`EpisodeResult.success`, for tools that read reports rather than run rollouts."""
    return reached_goal(episode["task"], episode["max_reward"])


@dataclass(frozen=True)
class EpisodeJob:
    ckpt: str
    task: str
    seed: int
    episode: int
    temporal_ensemble: bool
    render_size: tuple[int, int] | None
    shadows: bool
    max_steps: int | None = None
    record: bool = False
    amp: bool = False
    """bf16 autocast around the network (resolved by `maeact.precision.resolve_inference_precision`)."""
    channels_last: bool = False
    """The backbone and the images channels-last."""
    ensemble_k: float = ACT_ENSEMBLE_K
    """The temporal ensemble's weight exp(-k i) of its i-th oldest prediction (with ``temporal_ensemble``)."""
    execute_steps: int | None = None
    """Without the ensemble, steps of each chunk played before the next query (None: the whole chunk)."""
    task_oracle: bool = False
    """The true task routes the decoder instead of the prototype's belief (`maeact.modules.oracle`)."""
    multisample: int = DEFAULT_MULTISAMPLE
    """Samples per pixel of the render, as the training data's (`maeact.envs.render`)."""
    record_frames: bool = True
    """A recorded episode of a state-only policy renders the top camera for the recording (an image policy's
    recording holds the frames it sees either way); off, it records joints, actions, rewards and beliefs only."""


@dataclass
class EpisodeResult:
    task: str
    seed: int
    episode: int
    temporal_ensemble: bool
    max_reward: int
    episode_return: float
    task_accuracy: float | None
    """Share of the episode's control steps at which the prototype's belief (argmax psi) was the true task."""
    steps: int
    digest: str
    """sha1 of the episode's qpos trajectory: equal digests = identical rollouts (reproducibility checks)."""
    beliefs: list[int] | None = None
    """Control steps at which the prototype believed each of the policy's tasks (``recipe.data.tasks`` order):
    the episode's row of the confusion matrix (None without a prototype, or in an eval.json that predates it)."""
    frames: dict | None = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        return reached_goal(self.task, self.max_reward)


class RolloutWorker:
    """What one process keeps between episodes: the latest checkpoint's policy and one env per setting."""

    def __init__(self, device: str = "cpu") -> None:
        self.device = device
        """Where the policy runs (the physics and its observations stay on the host)."""
        self._policy_key: str | None = None
        self._policy: tuple | None = None
        self._envs: dict[tuple, object] = {}

    def policy(self, ckpt: str, channels_last: bool = False) -> tuple:
        """``(policy, recipe, processor)`` of ``ckpt``, reloaded when the file changes (the trainer's periodic
        selection rollouts write a new snapshot each time); only the latest is kept."""
        key = f"{ckpt}:{Path(ckpt).stat().st_mtime_ns}:{channels_last}"
        if key != self._policy_key:
            from maeact.checkpoint import load_policy
            from maeact.modules.embeddings import freeze_for_inference

            policy, recipe, processor = load_policy(ckpt, self.device)
            if channels_last:
                policy = policy.to(memory_format=torch.channels_last)
            freeze_for_inference(policy)  # its weights never change: the query bank is computed once
            self._policy, self._policy_key = (policy, recipe, processor), key
        assert self._policy is not None
        return self._policy

    def env(self, task: str, cameras: tuple[str, ...], size, shadows: bool, multisample: int, max_steps, slot: int = 0):
        """The env of these settings (``slot``: which of a lockstep group's envs, each its own physics)."""
        key = (task, cameras, size, shadows, multisample, max_steps, slot)
        if key not in self._envs:
            from maeact.envs.aloha import AlohaEnv
            from maeact.processor import DEFAULT_RENDER

            self._envs[key] = AlohaEnv(
                task,
                cameras=cameras,
                image_size=size or tuple(DEFAULT_RENDER["image_size"]),
                shadows=shadows,
                multisample=multisample,
                max_steps=max_steps,
            )
        return self._envs[key]

    def deploy(self, job: EpisodeJob):
        """``(DeployedPolicy, the policy's tasks, the cameras rendered)`` of ``job``'s episode (a recording
        renders the top camera of a state-only policy too)."""
        from maeact.deploy import DeployedPolicy

        policy, recipe, processor = self.policy(job.ckpt, job.channels_last)
        cameras = tuple(recipe.model.cameras) if recipe.model.observation == "images" else ()
        if job.record and job.record_frames and not cameras:
            cameras = ("top",)
        tasks = list(recipe.data.tasks)
        true_task = tasks.index(job.task) if job.task in tasks else -1
        deployed = DeployedPolicy(policy, recipe, processor, job.task, temporal_ensemble=job.temporal_ensemble,
                                  ensemble_k=job.ensemble_k, execute_steps=job.execute_steps, amp=job.amp,
                                  channels_last=job.channels_last,
                                  task_oracle=true_task if job.task_oracle else None)  # fmt: skip
        return deployed, tasks, cameras

    def run(self, job: EpisodeJob, on_step: Callable[[object, TensorDictBase], None] | None = None) -> EpisodeResult:
        """One evaluation episode; ``on_step(env, td)``, if given, sees the env and the step's tensordict right
        after each step (diagnostics measure the simulation there without running episodes of their own)."""
        from maeact.envs.aloha import RENDER_KEY

        deployed, tasks, cameras = self.deploy(job)
        env = self.env(job.task, cameras, job.render_size, job.shadows, job.multisample, job.max_steps)
        td = env.reset(start_td(job))
        trace = EpisodeTrace(job, tasks, cameras)
        for t in range(env.max_steps):
            action = deployed.act(td, first=t == 0)
            probs = trace.believe(deployed.task_probs())
            td["action"] = action
            # only the observations the policy reads are rendered (a recording shows every step)
            td[RENDER_KEY] = torch.tensor(job.record or deployed.queries_next())
            td = env.step(td)
            if on_step is not None:
                on_step(env, td)
            trace.step(td, action, probs, deployed.action_chunk)
            td = td["next"]
        return trace.result()


def start_td(job: EpisodeJob) -> TensorDictBase:
    """The reset input of ``job``'s episode: its start poses (:func:`start_objects`)."""
    from tensordict import TensorDict

    from maeact.envs.aloha import INIT_ENV_STATE_KEY

    return TensorDict({INIT_ENV_STATE_KEY: torch.as_tensor(start_objects(job.task, job.seed, job.episode))}, [])


class EpisodeTrace:
    """What one episode keeps as it is played: rewards, the prototype's beliefs, the qpos digest, the frames of a
    recording. One per episode, whether it is played alone or in a lockstep group (`maeact.evaluation.lockstep`)."""

    def __init__(self, job: EpisodeJob, tasks: list[str], cameras: tuple[str, ...]) -> None:
        self.job, self.cameras = job, cameras
        self.true_task = tasks.index(job.task) if job.task in tasks else -1
        self.rewards: list[float] = []
        self.beliefs = [0] * len(tasks)  # per step, the task the prototype believes (accuracy: the true one's share)
        self.digest = hashlib.sha1()
        self.frames: dict | None = None
        if job.record:
            self.frames = {k: [] for k in ("qpos", "action", "reward", "success", "images", "chunk", "probs")}

    def believe(self, probs: torch.Tensor | None) -> torch.Tensor | None:
        """Count the step's belief (psi of the query the action was chosen under); gives ``probs`` back."""
        if probs is not None:
            self.beliefs[int(probs.argmax())] += 1
        return probs

    def step(self, td: TensorDictBase, action: torch.Tensor, probs, chunk: Callable[[], torch.Tensor | None]) -> None:
        """After ``env.step``: the reward, the next qpos into the digest, and a recording's frame."""
        reward = float(td["next", "reward"].item())
        self.digest.update(td["next", "observation", "qpos"].numpy().tobytes())
        self.rewards.append(reward)
        frames = self.frames
        if frames is not None:
            obs = td["observation"]  # the observation the action was chosen from
            frames["qpos"].append(obs["qpos"].numpy())
            frames["action"].append(action.numpy())
            frames["reward"].append(reward)
            frames["success"].append(bool(td["next", "success"].item()))
            frames["images"].append({c: obs["images", c].permute(1, 2, 0).numpy() for c in self.cameras})
            played = chunk()
            frames["chunk"].append(None if played is None else played.numpy())
            frames["probs"].append(None if probs is None else probs.numpy())

    def result(self) -> EpisodeResult:
        job, beliefs, true_task = self.job, self.beliefs, self.true_task
        queried = sum(beliefs)
        return EpisodeResult(
            job.task,
            job.seed,
            job.episode,
            job.temporal_ensemble,
            int(max(self.rewards)),
            float(sum(self.rewards)),
            (beliefs[true_task] if true_task >= 0 else 0) / queried if queried else None,
            len(self.rewards),
            self.digest.hexdigest(),
            beliefs if queried else None,
            self.frames,
        )


_WORKER: RolloutWorker | None = None
"""This process's worker (a pool process runs many episodes; the inline path shares it too)."""
_DEVICE = "cpu"
"""The device of this process's worker's policy (:func:`worker_init`)."""


def worker_init(device: str = "cpu") -> None:
    """Pool initializer: one torch thread (a batch-1 policy gains nothing from more, and spin-waits), the
    policy on ``device``."""
    global _DEVICE
    torch.set_num_threads(1)
    _DEVICE = device


def worker() -> RolloutWorker:
    """This process's worker, made on first use (again when :func:`worker_init` named another device)."""
    global _WORKER
    if _WORKER is None or _WORKER.device != _DEVICE:
        _WORKER = RolloutWorker(_DEVICE)
    return _WORKER


def run_episode(job: EpisodeJob) -> EpisodeResult:
    """One evaluation episode in this process's worker (picklable entry point for a process pool)."""
    return worker().run(job)

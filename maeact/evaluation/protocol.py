"""`EvalProtocol`: everything that decides which episodes an evaluation plays and how (one typed, hashed value).

The CLI, the training's selection rollouts and the diagnostics build one and pass it, instead of a dozen keyword
arguments each. Its hash is recorded in ``eval.json`` (``protocol.hash``) and in the episode journal's header, so a
journal of another protocol (another group size G among them) is never resumed. How an evaluation is run (worker
processes, output folder, shard, recording) is not part of it: that changes no episode.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

from maeact.evaluation.rollout import EVAL_SEED_BASE, SEED_STRIDE, eval_seeds
from maeact.modules.config import ACT_ENSEMBLE_K

MODES = {"on": (True,), "off": (False,), "both": (True, False)}
"""``temporal_ensemble`` -> the modes run, in report order."""
DEFAULT_GROUP = 8
"""Episodes played in lockstep through one batched policy call (G); 1 plays each alone, at batch 1 (the reports
before groups). 8 from ``bench/eval.py --lockstep`` (results/bench/eval_lockstep.txt): 2.02x the episodes per
minute of batch 1 for a six-task MAE-ACT D 256, 1.77x for a two-task D 256 (16 lost on the two-task one)."""


@dataclass(frozen=True)
class EvalProtocol:
    """Which episodes, how each is executed, and how many share a policy call. Bad values are one-line errors."""

    tasks: tuple[str, ...] | None = None
    """Evaluated tasks (None: the checkpoint's own)."""
    episodes: int = 50
    """Episodes per task, mode and seed group."""
    seeds: int = 3
    """Seed groups; episode i of group s starts from seed s + i."""
    seed_base: int = EVAL_SEED_BASE
    """The first group's seed (`maeact.evaluation.SELECTION_SEED_BASE` for selection rollouts)."""
    temporal_ensemble: str = "both"
    """on | off | both."""
    ensemble_k: float = ACT_ENSEMBLE_K
    """The ensemble's weight exp(-k i) of its i-th oldest prediction (ACT's 0.01)."""
    execute_steps: int | None = None
    """Without the ensemble, steps of each chunk played before the next query (None: the whole chunk)."""
    max_steps: int | None = None
    """Episode length (None: the task's, 400)."""
    render_size: tuple[int, int] | None = None
    """HxW the scene is rendered at (None: as the training data was)."""
    shadows: bool | None = None
    """Shadows on/off (None: as the training data was)."""
    amp: bool | str = "auto"
    """bf16 autocast at inference: true, false or auto (`maeact.precision.resolve_inference_precision`)."""
    channels_last: bool | str = "auto"
    """Channels-last images and backbone: true, false or auto."""
    task_oracle: bool = False
    """A diagnostic: the true task routes the decoder (`maeact.modules.oracle`)."""
    group: int = DEFAULT_GROUP
    """G: at most this many episodes stepped in lockstep through one policy call per control step; a task's
    episodes are cut into as few groups as G allows, each as full as that allows (`maeact.evaluation.plan`)."""

    def __post_init__(self) -> None:
        if self.tasks is not None:
            object.__setattr__(self, "tasks", tuple(self.tasks))
        if self.render_size is not None:
            object.__setattr__(self, "render_size", tuple(int(x) for x in self.render_size))
        if self.temporal_ensemble not in MODES:
            raise ValueError(f"--temporal-ensemble must be on|off|both, got {self.temporal_ensemble!r}")
        if not isinstance(self.ensemble_k, int | float) or not math.isfinite(self.ensemble_k):
            raise ValueError(f"--te-k must be a finite number, got {self.ensemble_k}")
        object.__setattr__(self, "ensemble_k", float(self.ensemble_k))
        if self.episodes < 1 or self.seeds < 1:
            raise ValueError(
                f"evaluation needs >= 1 episode and >= 1 seed, got episodes={self.episodes}, seeds={self.seeds}"
            )
        if self.episodes >= SEED_STRIDE:
            raise ValueError(f"at most {SEED_STRIDE - 1} episodes per seed (seed groups are {SEED_STRIDE} apart)")
        if not isinstance(self.group, int) or self.group < 1:
            raise ValueError(f"--group must be a whole number >= 1 (episodes per policy call), got {self.group!r}")
        for name in ("amp", "channels_last"):
            value = getattr(self, name)
            if not isinstance(value, bool) and value != "auto":
                raise ValueError(f"{name} must be true, false or auto, got {value!r}")

    @classmethod
    def of(cls, protocol: EvalProtocol | None = None, **changes: Any) -> EvalProtocol:
        """``protocol`` (default: the defaults) with ``changes``; an unknown name is a one-line error."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise TypeError(f"unknown evaluation protocol setting {unknown[0]!r}; known: {', '.join(sorted(names))}")
        return dataclasses.replace(protocol or cls(), **changes)

    @property
    def modes(self) -> tuple[bool, ...]:
        """Temporal ensemble on/off of the modes run, in report order."""
        return MODES[self.temporal_ensemble]

    @property
    def seed_list(self) -> list[int]:
        return eval_seeds(self.seeds, self.seed_base)

    def resolved(self, recipe) -> EvalProtocol:
        """This protocol for ``recipe``'s checkpoint on this machine: the tasks named, amp / channels-last decided
        (what the hash and ``eval.json`` record). Checks what needs the policy (tasks, execute_steps, oracle)."""
        from maeact.envs.tasks import get_task

        tasks = tuple(self.tasks or recipe.data.tasks)
        if not tasks:
            raise ValueError("--tasks names no task; leave it out for the checkpoint's own tasks")
        for task in tasks:
            get_task(task)
        if self.task_oracle:
            oracle_check(recipe, tasks)
        chunk = recipe.model.chunk_size
        if self.execute_steps is not None and not 1 <= self.execute_steps <= chunk:
            raise ValueError(f"--execute-steps must be 1-{chunk} (the policy's chunk length), got {self.execute_steps}")
        fast = inference_settings(recipe, self.amp, self.channels_last)
        return dataclasses.replace(self, tasks=tasks, **fast)

    def digest(self, device: str = "cpu") -> str:
        """sha1 of the protocol's fields (after :meth:`resolved`: equal digests = the same episodes) and, off the
        CPU, of the policy's device type: floating-point sums differ between devices, so a journal or a shard of
        another device is not merged into this one's report (a CPU digest is the same as before devices counted)."""
        fields = dataclasses.asdict(self)
        if (kind := device_type(device)) != "cpu":
            fields["device"] = kind
        text = json.dumps(fields, sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()


def device_type(device: str) -> str:
    """``"cuda:1"`` -> ``"cuda"``: which kind of device a policy ran on (torch-free, for the protocol's digest)."""
    return str(device).split(":", 1)[0]


def oracle_check(recipe, tasks) -> None:
    """One-line errors for a task oracle that could change nothing or has no true task to give."""
    if not recipe.model.reads_task:
        raise ValueError(
            f"--task-oracle: {recipe.name} routes nothing by the task (positional queries, one shared head), so "
            "the oracle would change nothing; use it on MAE-ACT / AE-ACT or task-head rows"
        )
    unknown = [t for t in tasks if t not in recipe.data.tasks]
    if unknown:
        raise ValueError(
            f"--task-oracle: {', '.join(unknown)} is not one of the policy's tasks {list(recipe.data.tasks)}, so "
            "there is no true task to route by"
        )


def inference_settings(recipe, amp: bool | str, channels_last: bool | str) -> dict[str, bool]:
    """``{"amp": ..., "channels_last": ...}`` of this machine's rollouts of `recipe`'s policy (CPU workers)."""
    import torch

    from maeact.precision import resolve_inference_precision

    for name, value in (("amp", amp), ("channels_last", channels_last)):
        if not isinstance(value, bool) and value != "auto":
            raise ValueError(f"{name} must be true, false or auto, got {value!r}")
    size = tuple(recipe.data.image_size) if recipe.data.image_size else None
    resolved = resolve_inference_precision(amp, channels_last, recipe.model.observation, torch.device("cpu"), size)
    return dict(zip(("amp", "channels_last"), resolved, strict=True))

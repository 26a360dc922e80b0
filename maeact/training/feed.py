"""The Trainer's collector: demonstrations instead of environment rollouts.

``torchrl.trainers.Trainer`` iterates a collector and runs the optimisation hooks on every batch it yields.
Imitation learning has no rollouts, so :class:`DatasetFeed` yields one balanced training batch per optimiser
step from :class:`~maeact.data.dataset.TaskDatasets`, and implements the rest of what the Trainer calls on a
collector (``set_seed``, ``init_random_frames``, ``update_policy_weights_``, ``state_dict``, ``shutdown``).
Batches are a pure function of the sampler generator, so restoring its state resumes the exact sequence.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Iterator
from typing import Any

import torch
from tensordict import TensorDictBase

from maeact.data.dataset import TaskDatasets
from maeact.precision import images_channels_last


class DatasetFeed:
    """Yields ``steps - step`` training batches (``batch_size`` samples of every task each) on ``device``.

    Args:
        dataset: the task datasets.
        batch_size: samples per task per step (per process under DDP).
        steps: the step the feed stops at.
        generator: the sampler generator (seeded per rank by the caller; saved in checkpoints).
        device: where batches go.
        channels_last: lay images out channels-last (the backbone's memory format when that switch is on).

    ``wait_s`` accumulates the time spent producing batches (sampling, normalising, host-to-device copy), so a
    benchmark or the logs can tell how much of a step waits for data.
    """

    init_random_frames = 0

    def __init__(
        self,
        dataset: TaskDatasets,
        batch_size: int,
        *,
        steps: int,
        generator: torch.Generator,
        device: torch.device,
        channels_last: bool = False,
        step: int = 0,
    ) -> None:
        self.dataset = dataset
        self.batch_size = batch_size
        self.steps = steps
        self.generator = generator
        self.device = device
        self.channels_last = channels_last
        self.step = step
        self.wait_s = 0.0
        self.frames_per_batch = batch_size * len(dataset.tasks)

    def __iter__(self) -> Iterator[TensorDictBase]:
        batches = self.dataset.batches("train", self.batch_size, generator=self.generator)
        while self.step < self.steps:
            start = time.perf_counter()
            batch = self.place(next(batches))
            self.wait_s += time.perf_counter() - start
            self.step += 1
            yield batch

    def place(self, batch: TensorDictBase) -> TensorDictBase:
        """Move a batch where the model is, in the model's image memory format."""
        batch = batch.to(self.device, non_blocking=self.device.type == "cuda")
        return images_channels_last(batch) if self.channels_last else batch

    # -- what the Trainer calls on a collector -----------------------------------------------------------------
    def set_seed(self, seed: int, static_seed: bool = False) -> int:
        self.generator.manual_seed(seed)
        return seed

    def update_policy_weights_(self, *args: Any, **kwargs: Any) -> None:
        """No copy of the policy lives here: the learner's weights are the only ones."""

    def state_dict(self) -> OrderedDict:
        return OrderedDict(step=self.step, generator=self.generator.get_state())

    def load_state_dict(self, state_dict: OrderedDict) -> None:
        self.step = int(state_dict["step"])
        self.generator.set_state(state_dict["generator"])

    def shutdown(self, *args: Any, **kwargs: Any) -> None:
        """Nothing to stop: no workers, no environments."""

    def __repr__(self) -> str:
        return f"DatasetFeed(tasks={self.dataset.tasks}, batch_size={self.batch_size}, step={self.step}/{self.steps})"

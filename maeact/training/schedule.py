"""Learning-rate schedules: ACT's constant rate, or warm-up + cosine decay, as a ``LambdaLR`` stepped per step.

The factor is a pure function of the optimiser step, so a resumed run rebuilds the scheduler at its step
(``last_epoch``) and continues exactly where the interrupted one was.
"""

from __future__ import annotations

import math
from functools import partial

import torch

from maeact.config import TrainConfig


def lr_factor(step: int, *, schedule: str, warmup: int, steps: int, min_ratio: float) -> float:
    """Multiplier on every group's base rate before optimiser step ``step + 1`` (``step`` counts from 0)."""
    if warmup > 0 and step < warmup:
        return (step + 1) / warmup
    if schedule == "constant":
        return 1.0
    span = max(1, steps - warmup)
    progress = min(1.0, (step - warmup) / span)
    return min_ratio + (1.0 - min_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


def build_scheduler(
    optimizer: torch.optim.Optimizer, cfg: TrainConfig, steps: int, step: int = 0
) -> torch.optim.lr_scheduler.LambdaLR | None:
    """The run's scheduler positioned at ``step`` (None for a constant rate without warm-up)."""
    if cfg.lr_schedule == "constant" and cfg.warmup_steps == 0:
        return None
    fn = partial(lr_factor, schedule=cfg.lr_schedule, warmup=cfg.warmup_steps, steps=steps, min_ratio=cfg.lr_min_ratio)
    if step > 0:  # resuming: LambdaLR then needs each group's base rate, which it saved as "initial_lr"
        for group in optimizer.param_groups:
            group.setdefault("initial_lr", group["lr"])
    return torch.optim.lr_scheduler.LambdaLR(optimizer, fn, last_epoch=step - 1)

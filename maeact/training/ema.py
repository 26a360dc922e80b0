"""An exponential moving average of the policy's weights (as Diffusion Policy and robomimic evaluate).

The average lives beside the live parameters (same names, fp32) and is swapped into the policy for
evaluation with :meth:`EMAWeights.applied`, in place, so every view of the parameters (the loss module's
functional copy included) sees it. The decay warms up as ``min(decay, (1 + n) / (10 + n))`` so the first
steps are not dominated by the random initialisation.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager

import torch
from torch import nn


class EMAWeights:
    """``shadow <- d * shadow + (1 - d) * live`` after every optimiser step, for every floating parameter."""

    def __init__(self, policy: nn.Module, decay: float) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"EMA decay must be in (0, 1), got {decay}")
        self.decay = decay
        self.names = [n for n, p in policy.named_parameters() if p.is_floating_point()]
        params = dict(policy.named_parameters())
        self.live = [params[n] for n in self.names]
        self.shadow = [p.detach().clone() for p in self.live]
        self.updates = 0

    def current_decay(self) -> float:
        return min(self.decay, (1 + self.updates) / (10 + self.updates))

    @torch.no_grad()
    def update(self) -> None:
        weight = 1.0 - self.current_decay()
        torch._foreach_lerp_(self.shadow, [p.detach() for p in self.live], weight)
        self.updates += 1

    @contextmanager
    @torch.no_grad()
    def applied(self) -> Iterator[None]:
        """Inside the block the policy holds the averaged weights; the live ones come back after."""
        saved = [p.detach().clone() for p in self.live]
        for p, s in zip(self.live, self.shadow, strict=True):
            p.copy_(s)
        try:
            yield
        finally:
            for p, s in zip(self.live, saved, strict=True):
                p.copy_(s)

    def model_state(self, policy: nn.Module) -> dict[str, torch.Tensor]:
        """The policy's ``state_dict`` with the averaged weights (a drop-in ``model`` of a checkpoint)."""
        with self.applied():
            return {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}

    def load_model_state(self, state: Mapping[str, torch.Tensor], updates: int) -> None:
        """Restore the average from a checkpoint's ``ema`` entry (policy ``state_dict`` names)."""
        missing = [n for n in self.names if n not in state]
        if missing:
            raise ValueError(f"the checkpoint's EMA weights lack {len(missing)} parameters (e.g. {missing[0]})")
        with torch.no_grad():
            for s, n in zip(self.shadow, self.names, strict=True):
                s.copy_(state[n])
        self.updates = int(updates)

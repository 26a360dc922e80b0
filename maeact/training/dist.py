"""Data-parallel training across processes (``torchrun``): one process per device, gradients averaged each step.

torchrun sets ``RANK``, ``WORLD_SIZE``, ``LOCAL_RANK`` and the rendezvous address; without them training runs
in one process and every collective here is a no-op. The backend is ``nccl`` on CUDA and ``gloo`` on the CPU.

Gradients are averaged explicitly rather than through ``torch.nn.parallel.DistributedDataParallel``: the torchrl
loss keeps the policy functional (its parameters are swapped in with ``to_module`` on each call), and several
ablation rows leave whole modules without a gradient on a step (an expert or a task head no sample selected),
which DDP's reducer treats as an error or fills with zeros. Here a parameter without a gradient on every rank
keeps ``grad = None`` (AdamW skips it, exactly as in one process), and one that has a gradient on some ranks gets
their sum divided by the world size, as DDP computes it.
"""

from __future__ import annotations

import io
import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import timedelta
from typing import Any

import torch
import torch.distributed as dist
from torch import nn

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DistContext:
    """This process's place in the job: rank, world size and the device it trains on."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def is_main(self) -> bool:
        """Rank 0 logs, validates into ``best.pt`` and writes every file."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    # -- setup -------------------------------------------------------------------------------------------------
    @classmethod
    def from_env(cls, device: str = "auto") -> DistContext:
        """Join the torchrun job described by the environment (or run alone), on ``device``."""
        world_size = int(os.environ.get("WORLD_SIZE", "1"))
        rank = int(os.environ.get("RANK", "0"))
        local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        resolved = resolve_device(device, local_rank if world_size > 1 else None)
        if world_size > 1 and not dist.is_initialized():
            if resolved.type == "cuda":
                torch.cuda.set_device(resolved)
            backend = "nccl" if resolved.type == "cuda" else "gloo"
            dist.init_process_group(backend, rank=rank, world_size=world_size, timeout=timedelta(minutes=30))
            log.info("rank %d/%d joined (%s on %s)", rank, world_size, backend, resolved)
        return cls(rank, world_size, local_rank, resolved)

    def close(self) -> None:
        if self.distributed and dist.is_initialized():
            dist.destroy_process_group()

    # -- collectives -------------------------------------------------------------------------------------------
    def broadcast_parameters(self, module: nn.Module) -> None:
        """Start every rank from rank 0's weights and buffers."""
        if not self.distributed:
            return
        with torch.no_grad():
            for tensor in [*module.parameters(), *module.buffers()]:
                dist.broadcast(tensor.data, src=0)

    def average_gradients(self, params: Iterable[nn.Parameter]) -> None:
        """Mean of the gradients over ranks, in one flat all-reduce; see the module docstring for ``None``."""
        if not self.distributed:
            return
        params = list(params)
        if not params:
            return
        ref = params[0]
        has = torch.tensor([p.grad is not None for p in params], dtype=ref.dtype, device=ref.device)
        grads = [p.grad.reshape(-1) if p.grad is not None else torch.zeros_like(p).reshape(-1) for p in params]
        flat = torch.cat([*grads, has])
        dist.all_reduce(flat)
        counts = flat[-len(params) :]
        offset = 0
        for p, count in zip(params, counts.tolist(), strict=True):
            n = p.numel()
            if count == 0:
                p.grad = None
            else:
                if p.grad is None:
                    p.grad = torch.zeros_like(p)  # zeros_like keeps the parameter's memory format
                p.grad.copy_(flat[offset : offset + n].view(p.shape)).div_(self.world_size)
            offset += n

    def mean(self, values: dict[str, float]) -> dict[str, float]:
        """Average scalar metrics over ranks (validation over every rank's share of the batches)."""
        if not self.distributed or not values:
            return values
        keys = sorted(values)
        flat = torch.tensor([values[k] for k in keys], dtype=torch.float64, device=self.device)
        dist.all_reduce(flat)
        return {k: v / self.world_size for k, v in zip(keys, flat.tolist(), strict=True)}

    def gather(self, obj: Any) -> list[Any]:
        """Every rank's ``obj`` in rank order (each rank's RNG state for the checkpoint)."""
        if not self.distributed:
            return [obj]
        buffer = io.BytesIO()
        torch.save(obj, buffer)  # tensors inside plain pickles fail to unpickle in all_gather_object
        out: list[Any] = [None] * self.world_size
        dist.all_gather_object(out, buffer.getvalue())
        return [torch.load(io.BytesIO(blob), weights_only=True) for blob in out]


def resolve_device(device: str, local_rank: int | None = None) -> torch.device:
    """``auto`` -> CUDA when available, else CPU; under torchrun each process takes ``cuda:<LOCAL_RANK>``."""
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    resolved = torch.device(device)
    if resolved.type == "cuda":
        if not torch.cuda.is_available():
            raise RuntimeError(f"train.device={device!r} but CUDA is not available here; use train.device=cpu")
        if local_rank is not None and resolved.index is None:
            resolved = torch.device("cuda", local_rank)
    return resolved

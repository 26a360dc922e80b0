"""Policy benchmark: training step (forward + backward + AdamW) and single-step inference latency.

    .venv/bin/python -m bench.policy                      # reference ACT + small CPU configs
    .venv/bin/python -m bench.policy --skip-reference     # small configs only (seconds)

The reference config (one 480x640 camera, D 512, 7 decoder layers, batch 8) takes several seconds per training
step on a 2-core CPU, so its iteration counts are separate, small flags. Times are medians over the timed
iterations, after ``--warmup`` untimed ones. The loss is an inline masked L1 + 10 KL (ACT's), enough to time a
backward pass; the project's losses live in ``maeact.losses``. On a small shared CPU, OpenMP threads that wait
for a busy core can make small configs many times slower: compare ``--threads 1`` and check the load average
printed in the header.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential

from maeact.config import TrainConfig
from maeact.modules import ModelConfig, build_policy, parameter_table
from maeact.training.stepper import build_optimizer


@dataclass
class Case:
    name: str
    cfg: ModelConfig
    image_hw: tuple[int, int]
    train_iters: int
    infer_iters: int


def make_batch(
    cfg: ModelConfig, batch: int, image_hw: tuple[int, int], train: bool, device: str, channels_last: bool = False
) -> TensorDict:
    obs: dict = {"qpos": torch.randn(batch, cfg.qpos_dim)}
    if cfg.observation == "images":
        fmt = torch.channels_last if channels_last else torch.contiguous_format
        obs["images"] = {
            cam: torch.randint(0, 256, (batch, 3, *image_hw), dtype=torch.uint8).contiguous(memory_format=fmt)
            for cam in cfg.cameras
        }
    else:
        obs["env_state"] = torch.randn(batch, cfg.env_state_dim or 0)
    data: dict = {"observation": obs}
    if train:
        data["action"] = torch.randn(batch, cfg.chunk_size, cfg.action_dim)
        data["action_is_pad"] = torch.zeros(batch, cfg.chunk_size, dtype=torch.bool)
        data["task_id"] = torch.arange(batch) % cfg.num_tasks
    return TensorDict(data, batch_size=[batch]).to(device)


def timed(fn: Callable[[], None], iters: int, warmup: int, device: str) -> float:
    """Median seconds per call of ``fn``."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(iters):
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        start = time.perf_counter()
        fn()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def train_step_fn(policy: TensorDictSequential, data: TensorDict, amp: bool = False) -> Callable[[], None]:
    """One optimiser step (forward + L1 + 10 KL + backward + AdamW), under bf16 autocast when ``amp``.

    The optimiser is the trainer's own (`build_optimizer`: AdamW, two parameter groups, the fused kernel), so
    the step is what ``maeact train`` runs; the fused update alone is ~5x faster than torch's default
    ``foreach`` one at these sizes on this CPU."""
    device = torch.device(data.device if data.device is not None else "cpu")
    optimizer = build_optimizer(policy, TrainConfig(lr=1e-5, lr_backbone=1e-5, weight_decay=1e-4), device)
    valid = (~data["action_is_pad"]).unsqueeze(-1).float()
    device_type = device.type

    def step() -> None:
        with torch.autocast(device_type, dtype=torch.bfloat16, enabled=amp):
            out = policy(data.clone(False))
            l1 = ((out["action_pred"].float() - data["action"]).abs() * valid).sum() / valid.sum().clamp(min=1)
            mu, logvar = out["latent", "mu"].float(), out["latent", "logvar"].float()
            kl = (-0.5 * (1 + logvar - mu.square() - logvar.exp())).sum(-1).mean()
        optimizer.zero_grad(set_to_none=True)
        (l1 + 10 * kl).backward()
        optimizer.step()

    return step


def infer_fn(policy: TensorDictSequential, data: TensorDict, amp: bool = False) -> Callable[[], None]:
    device_type = data.device.type if data.device is not None else "cpu"

    def step() -> None:
        with torch.no_grad(), torch.autocast(device_type, dtype=torch.bfloat16, enabled=amp):
            policy(data.clone(False))

    return step


def run(case: Case, batch: int, warmup: int, device: str) -> tuple[str, int, float, float]:
    torch.manual_seed(0)
    policy = build_policy(case.cfg).to(device)
    params = parameter_table(policy)[-1][1]
    policy.train()
    train = timed(
        train_step_fn(policy, make_batch(case.cfg, batch, case.image_hw, True, device)),
        case.train_iters,
        warmup,
        device,
    )
    policy.eval()
    infer = timed(
        infer_fn(policy, make_batch(case.cfg, 1, case.image_hw, False, device)), case.infer_iters, warmup, device
    )
    return case.name, params, train, infer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=8, help="training batch size")
    parser.add_argument("--warmup", type=int, default=1, help="untimed iterations before timing")
    parser.add_argument("--ref-train-iters", type=int, default=2, help="timed training steps, reference config")
    parser.add_argument("--ref-infer-iters", type=int, default=3, help="timed inference steps, reference config")
    parser.add_argument("--small-train-iters", type=int, default=10, help="timed training steps, small configs")
    parser.add_argument("--small-infer-iters", type=int, default=30, help="timed inference steps, small configs")
    parser.add_argument("--skip-reference", action="store_true", help="only the small CPU configs")
    parser.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    parser.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (default: torch's)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)

    small = {"hidden_dim": 128, "ff_dim": 512, "enc_layers": 2, "cvae_layers": 2, "dropout": 0.1}
    cases = []
    if not args.skip_reference:
        cases.append(
            Case(
                "ACT reference, 1 cam 480x640, D512, 7 dec",
                ModelConfig(decoder_layers=7),
                (480, 640),
                args.ref_train_iters,
                args.ref_infer_iters,
            )
        )
    cases += [
        Case(
            "MAE-ACT U+K+H small, 1 cam 120x160, D128",
            ModelConfig(queries="mixture", heads="task", num_tasks=2, **small),
            (120, 160),
            args.small_train_iters,
            args.small_infer_iters,
        ),
        Case(
            "MAE-ACT U+K+H small, state-only (21), D128",
            ModelConfig(observation="state", env_state_dim=21, queries="mixture", heads="task", num_tasks=2, **small),
            (0, 0),
            args.small_train_iters,
            args.small_infer_iters,
        ),
    ]
    header = f"{'config':<44} {'params':>12} {'train step (ms)':>16} {'inference (ms)':>15}"
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(
        f"device {args.device}, torch threads {torch.get_num_threads()}, load average {load}, "
        f"train batch {args.batch}, inference batch 1"
    )
    print(header)
    print("-" * len(header))
    for case in cases:
        name, params, train, infer = run(case, args.batch, args.warmup, args.device)
        print(f"{name:<44} {params:>12,} {train * 1e3:>16.1f} {infer * 1e3:>15.1f}", flush=True)


if __name__ == "__main__":
    main()

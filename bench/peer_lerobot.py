"""LeRobot 0.4.4's `ACTPolicy` training step at the shapes of `bench/compare.py`: the peer this project is timed
against. Runs in a SCRATCH virtualenv (LeRobot pins torch < 2.11; it must never become a dependency):

    python3.11 -m venv /work/lerobot-venv && /work/lerobot-venv/bin/pip install lerobot==0.4.4
    /work/lerobot-venv/bin/python -m bench.peer_lerobot --shape small --steps 5

Same work as our step: forward (ResNet18 from random init, transformer, CVAE encoder), LeRobot's own L1 + 10 KL
loss, backward, AdamW over its two parameter groups; synthetic normalised inputs (LeRobot 0.4 normalises in its
processor pipeline, outside the policy). Prints one JSON line per shape: median seconds per step.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

SHAPES = {
    # name: (image H, W, dim_model, dim_feedforward, encoder layers, CVAE encoder layers)
    "small": (120, 160, 256, 1024, 2, 2),
    "reference": (480, 640, 512, 3200, 4, 4),
}
CHUNK, BATCH, JOINTS = 100, 8, 14


def build(shape: str):
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy

    h, w, dim, ff, enc, vae = SHAPES[shape]
    config = ACTConfig(
        input_features={
            "observation.state": PolicyFeature(FeatureType.STATE, (JOINTS,)),
            "observation.images.top": PolicyFeature(FeatureType.VISUAL, (3, h, w)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (JOINTS,))},
        chunk_size=CHUNK, n_action_steps=CHUNK, dim_model=dim, dim_feedforward=ff, n_encoder_layers=enc,
        n_vae_encoder_layers=vae, n_decoder_layers=1, pretrained_backbone_weights=None, device="cpu",
    )  # fmt: skip
    policy = ACTPolicy(config).train()
    batch = {
        "observation.state": torch.randn(BATCH, JOINTS),
        "observation.images.top": torch.rand(BATCH, 3, h, w),
        "action": torch.randn(BATCH, CHUNK, JOINTS),
        "action_is_pad": torch.zeros(BATCH, CHUNK, dtype=torch.bool),
    }
    return policy, batch


def time_steps(shape: str, steps: int, warmup: int) -> dict:
    torch.manual_seed(0)
    policy, batch = build(shape)
    optimizer = torch.optim.AdamW(policy.get_optim_params(), lr=1e-5, weight_decay=1e-4)
    times = []
    for i in range(warmup + steps):
        start = time.perf_counter()
        loss, _ = policy.forward(batch)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if i >= warmup:
            times.append(time.perf_counter() - start)
    params = sum(p.numel() for p in policy.parameters())
    return {"impl": "lerobot", "shape": shape, "mode": "fp32", "step_s": statistics.median(times), "steps": steps,
            "params": params, "torch": torch.__version__, "threads": torch.get_num_threads()}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", choices=[*SHAPES, "all"], default="all")
    parser.add_argument("--steps", type=int, default=5, help="timed steps per shape")
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1: comparable on shared cores)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    for shape in SHAPES if args.shape == "all" else [args.shape]:
        print(json.dumps(time_steps(shape, args.steps, args.warmup)), flush=True)


if __name__ == "__main__":
    main()

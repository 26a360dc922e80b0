"""Batch-1 policy latency (one evaluation query) under each inference setting: fp32 or bf16 autocast, images
contiguous or channels-last. The evidence behind `maeact.precision.resolve_inference_precision` (what
`maeact eval --amp auto --channels-last auto` choose).

    .venv/bin/python -m bench.inference [--repeats 50] [--threads 1]

Each case builds the recipe's real network (random weights: latency does not depend on them) and times
`DeployedPolicy`'s network call, the way a rollout queries it (inference mode, outputs cast back to fp32).
Run it alone: the cores are what is measured.
"""

from __future__ import annotations

import argparse
import time

import torch
from tensordict import TensorDict

import maeact  # noqa: F401  (sets MUJOCO_GL before anything imports mujoco)
from bench.train import D128
from maeact.config import load_recipe
from maeact.deploy import PolicyTap
from maeact.modules import build_policy
from maeact.precision import images_channels_last

CASES = (
    ("mini state-only, D 128", "mini/act_separate_transfer_cube", list(D128)),
    ("mini images 60x80", "mini/act_separate_transfer_cube_images", []),
    (
        "images 120x160, D 256",
        "mini/act_separate_transfer_cube_images",
        ["data.image_size=[120,160]", "model.hidden_dim=256", "model.ff_dim=1024"],
    ),
    ("reference 480x640 (D 512)", "act_separate_transfer_cube", []),
)
SETTINGS = (("fp32", False, False), ("fp32 + channels-last", False, True), ("bf16", True, False),
            ("bf16 + channels-last", True, True))  # fmt: skip


def observation(recipe) -> TensorDict:
    """One policy input at batch 1 (normalised qpos, [0, 1] images at the recipe's size)."""
    td = TensorDict({("observation", "qpos"): torch.randn(1, 14)}, [1])
    if recipe.model.observation == "images":
        h, w = recipe.data.image_size or (480, 640)
        for cam in recipe.model.cameras:
            td["observation", "images", cam] = torch.rand(1, 3, h, w)
    else:
        td["observation", "env_state"] = torch.randn(1, recipe.model.env_state_dim)
    return td


def latency_ms(recipe, amp: bool, channels_last: bool, repeats: int) -> float:
    torch.manual_seed(0)
    policy = build_policy(recipe.model).eval()
    if channels_last:
        policy = policy.to(memory_format=torch.channels_last)
    tap, td = PolicyTap(policy, amp=amp), observation(recipe)
    if channels_last:
        images_channels_last(td)
    with torch.inference_mode():
        for _ in range(5):
            tap(td.clone())
        start = time.perf_counter()
        for _ in range(repeats):
            tap(td.clone())
    return 1e3 * (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (rollout workers use 1)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"| case (batch 1, {args.threads} thread(s), ms per query) | " + " | ".join(s[0] for s in SETTINGS) + " |")
    print("| --- |" + " --- |" * len(SETTINGS))
    for name, recipe_name, overrides in CASES:
        recipe = load_recipe(recipe_name, overrides)  # env_state_dim derived from the tasks' object slots
        cells = []
        for _, amp, channels_last in SETTINGS:
            if channels_last and recipe.model.observation != "images":
                cells.append("-")
                continue
            cells.append(f"{latency_ms(recipe, amp, channels_last, args.repeats):.1f}")
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()

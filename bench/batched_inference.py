"""What batching evaluation episodes through one network would buy, and what it would cost in exactness.

    .venv/bin/python -m bench.batched_inference [--batches 1 2 4 10 20] [--repeats 10] [--threads 1]

Evaluation queries each episode's policy at batch 1 (`maeact.evaluation.rollout`): episodes run in lockstep
through one network would share its matrix products, but a row's floating-point result then depends on the
batch it is in, and 400 contact-rich steps turn that into another trajectory. This prints, per recipe and batch
size B, the network's time per query and per episode-step, and the largest deviation of a batched query's
predicted chunk from the same observation's batch-1 query (0 would mean batching is exact). Random weights
(latency does not depend on them), the query bank frozen as a rollout's is; run it alone.
"""

from __future__ import annotations

import argparse
import time

import torch

import maeact  # noqa: F401  (sets MUJOCO_GL before anything imports mujoco)
from bench.inference import observation
from maeact.config import load_recipe
from maeact.deploy import PolicyTap
from maeact.keys import ACTION_PRED
from maeact.modules import build_policy
from maeact.modules.embeddings import freeze_for_inference

CASES = (
    ("mini state-only ACT, D 256, 2 tasks", "mini/act_unified"),
    ("six-task MAE-ACT U+K+H, D 256", "mini/mae_act_ukh_six"),
)


def batch_of(recipe, size: int) -> torch.Tensor:
    """``size`` different policy inputs (seeded)."""
    torch.manual_seed(1)
    return torch.cat([observation(recipe) for _ in range(size)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 2, 4, 10, 20])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (rollout workers use 1)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"| case ({args.threads} thread(s), fp32) | B | ms per query | ms per episode-step | vs B=1 | "
          "max |batched - batch-1| of the chunk |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- |")
    for name, recipe_name in CASES:
        recipe = load_recipe(recipe_name)  # env_state_dim derived from the tasks' object slots
        torch.manual_seed(0)
        tap = PolicyTap(freeze_for_inference(build_policy(recipe.model).eval()))
        inputs = batch_of(recipe, max(args.batches))
        with torch.inference_mode():
            single = torch.cat([tap(inputs[i : i + 1].clone())[ACTION_PRED] for i in range(inputs.shape[0])])
            base = None
            for size in args.batches:
                td = inputs[:size]
                for _ in range(2):
                    out = tap(td.clone())
                start = time.perf_counter()
                for _ in range(args.repeats):
                    out = tap(td.clone())
                per_query = 1e3 * (time.perf_counter() - start) / args.repeats
                per_step = per_query / size
                base = base or per_step
                deviation = float((out[ACTION_PRED] - single[:size]).abs().max())
                print(f"| {name} | {size} | {per_query:.1f} | {per_step:.2f} | {base / per_step:.2f}x | "
                      f"{deviation:.1e} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()

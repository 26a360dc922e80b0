"""Gradient interference of a trained multi-task checkpoint: cosine between the tasks' loss gradients.

    python scripts/grad_cosine.py runs/cpu-study-2/act_unified_d256/seed0/last.pt [--batches 20] [--raw]

Rebuilds the run's dataset, policy and loss from the checkpoint's recipe, then for each of ``--batches``
balanced training batches takes the gradient of every task's share of the loss (Eq. 17, the same split
``train.grad_method=pcgrad`` uses) w.r.t. all parameters and prints the mean pairwise cosine, its spread, and
the fraction of batches where the tasks conflict (cosine < 0). ``train.grad_cosine_every`` logs the same
quantity during training; this script measures it on a finished checkpoint (the EMA weights unless ``--raw``).
"""

from __future__ import annotations

import argparse
import json
import statistics

import torch

from maeact.checkpoint import read_checkpoint, recipe_from_dict
from maeact.data.dataset import TaskDatasets
from maeact.losses import build_loss
from maeact.modules import build_policy
from maeact.training.stepper import mean_pairwise_cosine, task_gradients


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ckpt")
    parser.add_argument("--batches", type=int, default=20)
    parser.add_argument("--raw", action="store_true", help="the raw training weights instead of the EMA")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    payload = read_checkpoint(args.ckpt)
    recipe = recipe_from_dict(payload["recipe"])
    data = TaskDatasets.build(recipe.data, chunk_size=recipe.model.chunk_size, observation=recipe.model.observation)
    policy = build_policy(recipe.model)
    weights = payload["model"] if args.raw or payload.get("ema") is None else payload["ema"]
    policy.load_state_dict(weights)
    loss = build_loss(recipe.loss, policy, num_tasks=len(data.tasks))
    loss.per_task = True
    params = [p for p in policy.parameters() if p.requires_grad]
    batches = data.batches("train", recipe.train.batch_size, generator=torch.Generator().manual_seed(args.seed))
    torch.manual_seed(args.seed)
    cosines = []
    for _ in range(args.batches):
        grads = task_gradients(loss(next(batches))["task_losses"], params)
        cosines.append(float(mean_pairwise_cosine(grads)))
    result = {
        "checkpoint": args.ckpt,
        "step": payload["step"],
        "weights": "raw" if args.raw or payload.get("ema") is None else "ema",
        "batches": args.batches,
        "cosine_mean": statistics.fmean(cosines),
        "cosine_std": statistics.pstdev(cosines),
        "conflict_share": sum(c < 0 for c in cosines) / len(cosines),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()

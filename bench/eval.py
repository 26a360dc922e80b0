"""Evaluation throughput: episodes per minute with 1 and 2 workers, at 480x640 (images) and at the mini size.

    .venv/bin/python bench/eval.py [--episodes 4] [--data-root data]

Each case builds an UNTRAINED checkpoint of a recipe (real network, statistics from the real episodes), then
times `maeact.evaluation.evaluate` on full 400-step episodes of transfer cube with temporal ensemble (the costly
mode: a policy query every step). Image cases render the top camera at 480x640 like the collected data and
resize to the recipe's input size. Run it alone: the cores are what is measured.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch

import maeact  # noqa: F401  (before tensordict/dm_control: preloads triton ahead of EGL)
from maeact.checkpoint import save_checkpoint
from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.evaluation import evaluate
from maeact.modules import build_policy

CASES = (
    ("mini state-only (no rendering)", "mini/act_separate_transfer_cube", (480, 640)),
    ("mini images 60x80, rendered at 480x640", "mini/act_separate_transfer_cube_images", (480, 640)),
    ("mini images 60x80, rendered at 120x160", "mini/act_separate_transfer_cube_images", (120, 160)),
)


def untrained_checkpoint(recipe_name: str, data_root: str, folder: Path) -> Path:
    recipe = load_recipe(recipe_name, [f"data.root={data_root}", f"data.cache_dir={folder / 'cache'}",
                                       "data.max_episodes=4"])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=recipe.model.chunk_size, observation=recipe.model.observation,
                            progress=False)  # fmt: skip
    torch.manual_seed(0)
    return save_checkpoint(
        folder / "best.pt", recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor, step=0
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--data-root", default="data")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    torch.set_num_threads(1)
    print("| case | workers | episodes | wall s | episodes/min |")
    print("| --- | --- | --- | --- | --- |")
    for name, recipe, render in CASES:
        with tempfile.TemporaryDirectory() as tmp:
            ckpt = untrained_checkpoint(recipe, args.data_root, Path(tmp))
            for workers in args.workers:
                t0 = time.perf_counter()
                evaluate(ckpt, tasks=["transfer_cube"], episodes=args.episodes, seeds=1, temporal_ensemble="on",
                         workers=workers, render_size=render, shadows=False, out=Path(tmp) / f"ev{workers}",
                         progress=False)  # fmt: skip
                wall = time.perf_counter() - t0
                print(f"| {name} | {workers} | {args.episodes} | {wall:.1f} | {60 * args.episodes / wall:.2f} |",
                      flush=True)  # fmt: skip


if __name__ == "__main__":
    main()

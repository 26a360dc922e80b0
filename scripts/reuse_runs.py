"""Link finished runs of another study that trained exactly a recipe's configuration, instead of retraining them.

    .venv/bin/python scripts/reuse_runs.py mini/act_separate_insertion_six [more recipes] results/cpu-study-2 \
        --into results/six-tasks

A separate policy sees only its own task's objects, so the six-task study's separate insertion row is the second
study's ``study/act_separate_insertion_d256`` under another name. A finished run of ``<root>/<row>/seed<k>/``
(its config.yaml, eval.json and timing.txt) is reused when its recorded configuration equals the recipe's in
everything but the labels (name, description, paper row), the run folder, the training seed and the thread count;
``train.amp``/``channels_last: auto`` are compared as what they mean on a CPU. Each match becomes a relative
symlink ``<into>/<recipe stem>/seed<k>`` (never replacing a folder that is there), so the figures file it under
the recipe's row and `scripts/study_row.sh` skips it as done. Prints one line per link.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import torch

from maeact.config import RecipeConfig, RecipeError, load_recipe, to_dict
from maeact.fastpath import resolve_fast_path

IGNORED = {"name", "description", "paper_row", "out"}
"""Top-level keys that label a run rather than configure it."""
IGNORED_TRAIN = {"seed", "num_threads"}
"""Training keys that do not make a run another configuration (the seed names the run; threads only time it)."""


def configuration(recipe: RecipeConfig) -> dict:
    """What a run of ``recipe`` trains, as a dict comparable across studies."""
    cfg = to_dict(resolve_fast_path(recipe, torch.device("cpu")))
    for key in IGNORED:
        cfg.pop(key, None)
    for key in IGNORED_TRAIN:
        cfg["train"].pop(key, None)
    return cfg


def finished_runs(root: Path) -> list[Path]:
    """``<root>/<row>/seed<k>`` folders holding a whole result (the files `scripts/study_row.sh` copies)."""
    return sorted(
        run for run in root.glob("*/seed*")
        if all((run / name).is_file() for name in ("config.yaml", "eval.json", "timing.txt"))
    )  # fmt: skip


def recorded_runs(root: Path) -> list[tuple[dict, int, Path]]:
    """(configuration, training seed, run folder) of every finished run under ``root``, read once for all recipes."""
    runs = []
    for run in finished_runs(root):
        try:
            recorded = load_recipe(run / "config.yaml")
        except RecipeError:
            continue  # written by an older schema: not provably the same run
        runs.append((configuration(recorded), recorded.train.seed, run))
    return runs


def link_runs(recipe_name: str, recorded: list[tuple[dict, int, Path]], into: Path) -> list[Path]:
    """Symlink each recorded run of ``recipe_name``'s configuration as ``<into>/<stem>/seed<k>``; the links made."""
    wanted = configuration(load_recipe(recipe_name))
    made = []
    row = into / recipe_name.rsplit("/", 1)[-1]
    for seed, run in ((seed, run) for cfg, seed, run in recorded if cfg == wanted):
        link = row / f"seed{seed}"
        if link.exists() or link.is_symlink():
            continue
        row.mkdir(parents=True, exist_ok=True)
        link.symlink_to(os.path.relpath(run.resolve(), row.resolve()))
        made.append(link)
    return made


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recipes", nargs="+", help="recipes to find runs of, e.g. mini/act_separate_insertion_six")
    parser.add_argument("root", type=Path, help="another study's results, e.g. results/cpu-study-2")
    parser.add_argument("--into", type=Path, required=True, help="this study's results, e.g. results/six-tasks")
    args = parser.parse_args(argv)
    if not args.root.is_dir():
        print(f"reuse_runs: no results folder {args.root}; nothing to reuse", file=sys.stderr)
        return 0
    recorded = recorded_runs(args.root)
    for recipe in args.recipes:
        try:
            links = link_runs(recipe, recorded, args.into)
        except RecipeError as e:
            print(f"reuse_runs: {e}", file=sys.stderr)
            return 2
        for link in links:
            print(f"{recipe} seed {link.name.removeprefix('seed')}: reused {link} -> {os.readlink(link)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

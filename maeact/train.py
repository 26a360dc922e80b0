"""``maeact train``: train a recipe (``recipe=<name or path> key=value ...``) or list the recipes (``--list``).

The training itself lives in :mod:`maeact.training`; this module is the entry point and its command line.
Under ``torchrun --nproc_per_node N -m maeact.cli train recipe=...`` (or ``-m maeact.train``) every process runs
the same command and the job trains data-parallel.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from maeact.config import RECIPES_DIR, RecipeError, load_recipe
from maeact.training import train

__all__ = ["list_recipes", "main_train", "run_train_cli", "train"]

log = logging.getLogger(__name__)
USAGE = "usage: maeact train recipe=<name or path> [key=value ...]  |  maeact train --list"


def list_recipes(root: Path = RECIPES_DIR) -> list[tuple[str, str]]:
    """``(name, description)`` of every recipe under ``root``; files and folders starting with ``_`` are parts."""
    found = []
    for path in sorted(root.rglob("*.yaml")):
        rel = path.relative_to(root)
        if any(part.startswith("_") for part in rel.parts):
            continue
        found.append((rel.with_suffix("").as_posix(), load_recipe(path).description))
    return found


def format_recipe_list(root: Path = RECIPES_DIR) -> str:
    recipes = list_recipes(root)
    width = max((len(name) for name, _ in recipes), default=0)
    return "\n".join(f"{name:<{width}}  {description}" for name, description in recipes)


def main_train(recipe: str | None, overrides: Sequence[str] = (), list_recipes: bool = False) -> int:
    """Train ``recipe`` with ``overrides`` and print the run folder, or print the recipe list; returns 0.

    Raises the library's one-line errors (``RecipeError``, ``CheckpointError``, ``RunFolderError`` are
    ``ValueError``; a missing dataset is ``FileNotFoundError``) for the caller to print.
    """
    if list_recipes:
        print(format_recipe_list())
        return 0
    if recipe is None:
        raise RecipeError(f"no recipe given; {USAGE} (`maeact train --list` shows the recipes)")
    if int(os.environ.get("RANK", "0")) != 0:
        logging.getLogger("maeact").setLevel(logging.WARNING)  # one voice per job
    out = train(load_recipe(recipe, list(overrides)))
    if int(os.environ.get("RANK", "0")) == 0:
        print(f"run folder: {out}")
    return 0


def parse_train_args(argv: Sequence[str]) -> tuple[str | None, list[str], bool]:
    """``["recipe=x", "train.lr=1e-4", ...]`` or ``["--list"]`` -> ``(recipe, overrides, list_recipes)``."""
    recipe, overrides, listing = None, [], False
    for arg in argv:
        if arg in ("--list", "-l"):
            listing = True
        elif arg.startswith("recipe="):
            recipe = arg.split("=", 1)[1]
        elif arg.startswith("-"):
            raise RecipeError(f"unknown option {arg!r}; {USAGE}")
        else:
            overrides.append(arg)
    return recipe, overrides, listing


def run_train_cli(argv: Sequence[str]) -> int:
    """``maeact train`` with the arguments after ``train``; returns the exit code."""
    return main_train(*parse_train_args(argv))


def _main() -> int:  # python -m maeact.train ... (also under torchrun)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("maeact").setLevel(logging.INFO)
    try:
        return run_train_cli(sys.argv[1:])
    except (ValueError, FileNotFoundError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(_main())

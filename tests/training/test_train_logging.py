"""Training loggers: wandb offline beside the CSV metrics."""

from __future__ import annotations

from maeact.config import load_recipe
from tests.conftest import TINY_MODEL


def test_wandb_offline_logging(tiny_dataset_root, tmp_path):
    from maeact.training import train

    recipe = load_recipe(None, [f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}",
                                "model.observation=state", *TINY_MODEL, "train.steps=2", "train.val_every=2",
                                "train.device=cpu", "train.log_every=1", "logger=wandb",
                                f"out={tmp_path / 'run'}"])  # fmt: skip
    run = train(recipe, progress=False)
    offline = list((run / "wandb").glob("offline-run-*"))
    assert len(offline) == 1 and list(offline[0].glob("*.wandb"))
    assert (run / "metrics" / "scalars" / "train").is_dir()  # CSV is always written too

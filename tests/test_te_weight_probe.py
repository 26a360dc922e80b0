"""scripts/te_weight_probe.py: one selection-seed evaluation per checkpoint and ensemble weight, reused when done."""

from __future__ import annotations

import pytest
import torch

from maeact.checkpoint import save_checkpoint
from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.evaluation import SELECTION_SEED_BASE
from maeact.modules import build_policy
from tests.scripts import load_script

from .conftest import TINY_MODEL

probe_script = load_script("scripts/te_weight_probe.py")


@pytest.fixture(scope="module")
def ckpt(tiny_dataset_root, tmp_path_factory):
    """A real (untrained) state-only MAE-ACT checkpoint in a run-like folder ``<row>/seed0/best_success.pt``."""
    tmp = tmp_path_factory.mktemp("probe")
    recipe = load_recipe(None, ["name=tiny", f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp / 'cache'}",
                                "data.tasks=[transfer_cube,insertion]", "model.observation=state",
                                "model.queries=mixture", "model.heads=task", *TINY_MODEL])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)
    torch.manual_seed(0)
    path = tmp / "tiny_row" / "seed0" / "best_success.pt"
    path.parent.mkdir(parents=True)
    return save_checkpoint(path, recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor, step=0)


def test_probe_runs_on_the_selection_seeds_and_reuses_a_finished_evaluation(ckpt, tmp_path, monkeypatch):
    folder = probe_script.run_folder(tmp_path, ckpt, -0.5)
    assert folder == tmp_path / "tiny_row" / "seed0" / "k-0.5"
    report = probe_script.probe(ckpt, -0.5, ["transfer_cube"], 1, folder, workers=1)
    assert report["protocol"]["seeds"] == [SELECTION_SEED_BASE] and report["protocol"]["temporal_ensemble_k"] == -0.5
    assert {e["temporal_ensemble"] for e in report["episodes"]} == {True}
    cell = probe_script.cells(report, ["transfer_cube"])["transfer_cube"]
    assert cell["episodes"] == 1 and 0.0 <= cell["success"] <= cell["stage_1"] <= 1.0

    def no_rerun(*args, **kwargs):
        raise AssertionError("a finished evaluation of the same checkpoint and protocol was rerun")

    monkeypatch.setattr(probe_script, "evaluate", no_rerun)
    assert probe_script.probe(ckpt, -0.5, ["transfer_cube"], 1, folder, workers=1)["episodes"] == report["episodes"]
    with pytest.raises(AssertionError, match="was rerun"):  # another k is another evaluation
        probe_script.probe(ckpt, 0.2, ["transfer_cube"], 1, folder, workers=1)

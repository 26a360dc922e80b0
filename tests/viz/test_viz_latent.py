"""viz/latent.py: the latent figure from a tiny real checkpoint, the scores on data with a known answer, errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib.image
import pytest
import torch

from maeact.checkpoint import save_checkpoint
from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.modules import build_policy
from viz import latent as viz

TINY_MODEL = ["model.hidden_dim=32", "model.ff_dim=64", "model.enc_layers=1", "model.cvae_layers=1",
              "model.chunk_size=10"]  # fmt: skip


@pytest.fixture(scope="module")
def tiny_ckpt(tiny_dataset_root, tmp_path_factory) -> Path:
    """An untrained MAE-ACT U+K+H state-only checkpoint on the two tiny real datasets."""
    tmp = tmp_path_factory.mktemp("latent_ckpt")
    recipe = load_recipe(None, ["name=tiny_latent", f"data.root={tiny_dataset_root}",
                                f"data.cache_dir={tmp / 'cache'}", "data.tasks=[transfer_cube,insertion]",
                                "model.observation=state", "model.queries=mixture", "model.heads=task",
                                *TINY_MODEL])  # fmt: skip
    data = TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)
    torch.manual_seed(0)
    return save_checkpoint(
        tmp / "best.pt", recipe=recipe, policy=build_policy(recipe.model), processor=data.processor, step=0
    )


def test_figure_from_checkpoint(tiny_ckpt, tmp_path):
    out, result = viz.main(["--ckpt", str(tiny_ckpt), "--batches", "3", "--batch-size", "8", "--out",
                            str(tmp_path / "fig" / "latent.png")])  # fmt: skip
    assert out.stat().st_size > 10_000
    image = matplotlib.image.imread(out)
    assert image.shape[:2] == (560, 640)
    n = 3 * 8 * 2  # batches x per task x tasks
    assert result.mu.shape == (n, 32) and result.projection.shape == (n, 2)
    assert result.tasks == ["transfer_cube", "insertion"] and torch.bincount(result.task_id).tolist() == [24, 24]
    assert math.isfinite(result.score) and result.score >= 0 and 0.0 <= result.probe_accuracy <= 1.0
    assert result.symkl.shape == (2, 2) and torch.allclose(result.symkl, result.symkl.T)
    saved = json.loads(out.with_suffix(".json").read_text())
    assert saved["symkl_mean"] == pytest.approx(result.score) and saved["samples"] == {
        "transfer_cube": 24,
        "insertion": 24,
    }
    # the same seed draws the same batches: the figure is reproducible
    again = viz.latents_from_checkpoint(tiny_ckpt, batches=3, batch_size=8)
    assert torch.equal(again.mu, result.mu)


def test_scores_separate_what_is_separate():
    gen = torch.Generator().manual_seed(0)
    n, z = 200, 32
    task_id = torch.arange(n) % 2
    logvar = torch.full((n, z), -2.0)
    apart = torch.randn(n, z, generator=gen) * 0.3 + (task_id[:, None] * 2 - 1) * 1.0
    mixed = torch.randn(n, z, generator=gen) * 0.3
    far = viz.analyse(apart, logvar, task_id, ["a", "b"])
    near = viz.analyse(mixed, logvar, task_id, ["a", "b"])
    assert far.probe_accuracy == 1.0 and near.probe_accuracy < 0.75
    assert far.score > 100 * near.score
    # the class means differ along one direction: PCA finds it as the first axis
    assert far.explained[0] > 0.5 and far.projection.shape == (n, 2)
    assert (far.projection[task_id == 0, 0].mean() * far.projection[task_id == 1, 0].mean()) < 0


def test_pca_matches_eigh():
    x = torch.randn(50, 8, generator=torch.Generator().manual_seed(1)) * torch.arange(1, 9)
    proj, explained = viz.pca_2d(x)
    centred = x.double() - x.double().mean(0)
    values, vectors = torch.linalg.eigh(centred.T @ centred)  # ascending: the last two are the principal axes
    ref = centred @ vectors[:, [-1, -2]]
    assert torch.allclose(proj.double().abs(), ref.abs(), atol=1e-4)  # equal up to each axis's sign
    assert explained == pytest.approx(((values[-1] / values.sum()).item(), (values[-2] / values.sum()).item()))


def test_single_task_has_no_score(tmp_path):
    mu = torch.randn(10, 4)
    result = viz.analyse(mu, torch.zeros(10, 4), torch.zeros(10, dtype=torch.long), ["transfer_cube"])
    assert result.score is None and result.probe_accuracy is None
    out = viz.plot_latents(result, tmp_path / "one.png")
    assert out.stat().st_size > 5_000


def test_errors(tiny_ckpt, tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        viz.latents_from_checkpoint(tmp_path / "missing.pt")
    (tmp_path / "bad.pt").write_text("not a checkpoint")
    with pytest.raises(ValueError, match="is not a maeact checkpoint"):
        viz.latents_from_checkpoint(tmp_path / "bad.pt")
    with pytest.raises(ValueError, match=r"split must be one of train\|val"):
        viz.latents_from_checkpoint(tiny_ckpt, split="test")
    with pytest.raises(FileNotFoundError, match=r"dataset folder .* does not exist"):
        viz.latents_from_checkpoint(tiny_ckpt, data_root=tmp_path / "nodata")
    with pytest.raises(ValueError, match="no CVAE posterior"):
        viz.posterior_module(torch.nn.Sequential())

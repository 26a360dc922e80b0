"""scripts/prototype_probe.py: the prototype's accuracy on the demonstrations, and its belief over rollout steps."""

from __future__ import annotations

import itertools

import pytest
import torch

from maeact.checkpoint import save_checkpoint
from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.evaluation import evaluate
from maeact.modules import build_policy
from tests.scripts import load_script

from .conftest import TINY_MODEL

probe_script = load_script("scripts/prototype_probe.py")


def _ckpt(root, tmp, extra: list[str]):
    recipe = load_recipe(None, ["name=tiny", f"data.root={root}", f"data.cache_dir={tmp / 'cache'}",
                                "data.tasks=[transfer_cube,insertion]", "model.observation=state", *TINY_MODEL,
                                *extra])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)
    torch.manual_seed(0)
    return save_checkpoint(tmp / "best.pt", recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor,
                           step=0)  # fmt: skip


@pytest.fixture(scope="module")
def mae_ckpt(tiny_dataset_root, tmp_path_factory):
    """A real (untrained) state-only MAE-ACT checkpoint with statistics from real episodes."""
    return _ckpt(tiny_dataset_root, tmp_path_factory.mktemp("mae"), ["model.queries=mixture", "model.heads=task"])


def test_demo_accuracy_is_per_task_for_both_latents_and_repeatable(mae_ckpt):
    first = probe_script.demo_accuracy(str(mae_ckpt), batches=2, batch_size=8)
    assert first == probe_script.demo_accuracy(str(mae_ckpt), batches=2, batch_size=8)  # the same batches and z
    assert set(first["samples_per_task"]) == {"transfer_cube", "insertion"}
    assert all(n > 0 for n in first["samples_per_task"].values())
    for mode in ("posterior_z", "z0"):
        assert set(first[mode]) == {"transfer_cube", "insertion"}
        assert all(0.0 <= acc <= 1.0 for acc in first[mode].values())


def test_demo_accuracy_refuses_a_policy_without_a_prototype(tiny_dataset_root, tmp_path):
    ckpt = _ckpt(tiny_dataset_root, tmp_path, [])
    with pytest.raises(SystemExit, match="has no task prototype"):
        probe_script.demo_accuracy(str(ckpt), batches=1)


def test_belief_runs_cover_every_recorded_step(mae_ckpt, tmp_path):
    report = evaluate(mae_ckpt, tasks=["insertion"], episodes=2, seeds=1, max_steps=9, record=2,
                      temporal_ensemble="on", out=tmp_path, progress=False)  # fmt: skip
    result = probe_script.belief_runs(report["recording"])
    assert set(result["episodes"]) == {"0", "1"}
    for episode in result["episodes"].values():
        runs = episode["runs"]
        assert runs[0][1] == 0 and runs[-1][2] == 8  # from the first step to the last
        assert all(a[2] + 1 == b[1] and a[0] != b[0] for a, b in itertools.pairwise(runs))  # contiguous
        assert sum(episode["step0"].values()) == pytest.approx(1.0, abs=1e-2)

"""Shared fixtures: tiny real datasets (small images, no shadows) collected once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from maeact.data.collect import collect

# One thread: on 2 shared cores, two torch threads make small ops 15-70x slower whenever another job holds a core.
torch.set_num_threads(1)

TINY_MODEL = ["model.hidden_dim=32", "model.ff_dim=64", "model.enc_layers=1", "model.cvae_layers=1",
              "model.chunk_size=10"]  # fmt: skip
"""Overrides of a toy-size model (D 32, one layer each, C 10)."""
TINY_MAE_ACT = ["data.tasks=[transfer_cube,insertion]", "model.observation=state", *TINY_MODEL,
                "model.queries=mixture", "model.heads=task"]  # fmt: skip
"""The MAE-ACT row (prototype, mixture queries, task heads) at toy size, state-only."""

TINY = {"image_size": (24, 32), "shadows": False, "progress": False}


@pytest.fixture(scope="session")
def tiny_dataset_root(tmp_path_factory) -> Path:
    """Two scripted episodes per task at 24x32, top camera, in data/sim_<task>_scripted folders."""
    root = tmp_path_factory.mktemp("data")
    for task in ("transfer_cube", "insertion"):
        collect(task, 2, root / f"sim_{task}_scripted", seed=0, **TINY)
    return root


@pytest.fixture(scope="session")
def tiny_cube(tiny_dataset_root) -> Path:
    return tiny_dataset_root / "sim_transfer_cube_scripted"

"""Shared fixtures: tiny real datasets (small images, no shadows) collected once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from maeact.data.collect import collect

# One thread: on 2 shared cores, two torch threads make small ops 15-70x slower whenever another job holds a core.
torch.set_num_threads(1)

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

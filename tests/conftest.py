"""Shared fixtures: tiny real datasets (small images, no shadows) collected once per test run."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch
from filelock import FileLock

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

SIMULATION_FIXTURES = {"tiny_dataset_root", "tiny_cube"}
"""Fixtures that collect scripted episodes in MuJoCo: a test using one is a simulation test."""
SIMULATION_MODULES = {"test_reliability", "test_collect", "test_evaluate", "test_env", "test_rewards", "test_gym",
                      "test_rerun", "test_diagnose", "test_diagnose_probes", "test_package", "test_pool",
                      "test_gpu_check", "test_study_reports"}  # fmt: skip
"""Modules whose tests step the simulation, spawn processes, build a wheel or draw every study's figures."""


def pytest_collection_modifyitems(config, items) -> None:
    """Mark every test that simulates episodes, trains through a subprocess or is slow as ``simulation``:
    ``make test-fast`` (``-m "not simulation"``) is the inner loop without them, ``make test`` runs everything."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module is not None else ""
        if (SIMULATION_FIXTURES & set(getattr(item, "fixturenames", ()))
                or module in SIMULATION_MODULES or item.get_closest_marker("slow")):  # fmt: skip
            item.add_marker(pytest.mark.simulation)


def _collect_tiny(root: Path) -> None:
    # Two worker processes, one episode each: the other xdist worker is usually blocked on the lock meanwhile, so
    # its core renders instead of idling (93.5 -> 48.6 s alone on 2 cores; the files are the same for any number
    # of workers, tests/data/test_collect.py).
    for task in ("transfer_cube", "insertion"):
        collect(task, 2, root / f"sim_{task}_scripted", seed=0, workers=2, **TINY)


@pytest.fixture(scope="session")
def tiny_dataset_root(tmp_path_factory, worker_id) -> Path:
    """Two scripted episodes per task at 24x32, top camera, in data/sim_<task>_scripted folders.

    Collected once per test run, not once per xdist worker (1600 rendered frames, ~50-95 s here): the first worker
    to get here collects it under a lock in the run's shared temp folder (above the workers' own), the others wait
    and use the same files. Tests read the episodes; a dataset cache built beside them under ``.cache`` is safe to
    share, its builds being atomic (tests/data/test_dataset.py).
    """
    base = tmp_path_factory.getbasetemp()
    root = (base if worker_id == "master" else base.parent) / "tiny_data"  # "master": not under xdist
    with FileLock(f"{root}.lock"):
        done = root / ".collected"
        if not done.is_file():
            shutil.rmtree(root, ignore_errors=True)  # a worker that died half-way leaves a partial folder
            _collect_tiny(root)
            done.touch()
    return root


@pytest.fixture(scope="session")
def tiny_cube(tiny_dataset_root) -> Path:
    return tiny_dataset_root / "sim_transfer_cube_scripted"

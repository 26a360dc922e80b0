"""Shared fixtures: tiny real datasets (small images, no shadows) collected once per test run."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
import torch
from filelock import FileLock

from maeact.data.collect import collect

# One thread: on 2 shared cores, two torch threads make small ops 15-70x slower whenever another job holds a core.
# The processes the tests start (the CLI, a study's stages, torchrun's ranks) inherit it through the environment.
torch.set_num_threads(1)
os.environ.setdefault("OMP_NUM_THREADS", "1")

TINY_MODEL = ["model.hidden_dim=32", "model.ff_dim=64", "model.enc_layers=1", "model.cvae_layers=1",
              "model.chunk_size=10"]  # fmt: skip
"""Overrides of a toy-size model (D 32, one layer each, C 10)."""
TINY_MAE_ACT = ["data.tasks=[transfer_cube,insertion]", "model.observation=state", *TINY_MODEL,
                "model.queries=mixture", "model.heads=task"]  # fmt: skip
"""The MAE-ACT row (prototype, mixture queries, task heads) at toy size, state-only."""

TINY = {"image_size": (24, 32), "shadows": False, "multisample": 0, "progress": False}
"""The tiny datasets' collection settings: no shadows and no multisampling (each halves a software-GL frame)."""

SIMULATION_FIXTURES = {"tiny_dataset_root", "tiny_cube"}
"""Fixtures that collect scripted episodes in MuJoCo: a test using one is a simulation test."""
SIMULATION_MODULES = {"test_reliability", "test_collect", "test_evaluate", "test_env", "test_rewards", "test_gym",
                      "test_rerun", "test_diagnose", "test_diagnose_probes", "test_package", "test_pool",
                      "test_gpu_check", "test_study_reports"}  # fmt: skip
"""Modules whose tests step the simulation, spawn processes, build a wheel or draw every study's figures."""


LONGEST = (
    "tests/study/test_study.py::test_a_study_killed_half_way",
    "tests/project/test_gpu_check.py::",
    "tests/study/test_study.py::test_a_failed_stage",
    "tests/training/test_reliability.py::test_ddp_ranks_agree",
    "tests/viz/test_viz_precision_pairs.py::test_precision_pairs_figure",
    "tests/training/test_reliability.py::test_every_bad_input",
    "tests/evaluation/test_evaluate.py::test_trainer_evaluates_rollouts",
    "tests/training/test_reliability.py::test_training_killed_anywhere",
    "tests/data/test_collect.py::test_multisampling_is_a_dataset_setting",
    "tests/envs/test_six_tasks.py::test_six_task_mae_act_trains_and_evaluates",
    "tests/training/test_reliability.py::test_interrupted_collection",
    "tests/training/test_reliability.py::test_evaluation_killed_half_way",
    "tests/training/test_train_logging.py::test_wandb",
    "tests/recording/test_run_recording.py::test_a_run_killed_inside_the_recording_write",
)
"""Node id prefixes of the longest tests, longest first (``--durations`` on the 2-core AVX2 machine, 2026-12-25):
started first, so that none of them is left running alone at the end."""


def pytest_collection_modifyitems(config, items) -> None:
    """Mark every test that simulates episodes, trains through a subprocess or is slow as ``simulation``:
    ``make test-fast`` (``-m "not simulation"``) is the inner loop without them, ``make test`` runs everything.
    Then spread the longest tests over the xdist workers (:func:`longest_first`)."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module is not None else ""
        if (SIMULATION_FIXTURES & set(getattr(item, "fixturenames", ()))
                or module in SIMULATION_MODULES or item.get_closest_marker("slow")):  # fmt: skip
            item.add_marker(pytest.mark.simulation)
    items[:] = longest_first(items, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))


def longest_first(items: list, workers: int) -> list:
    """``items`` reordered so that each of ``workers`` starts with its share of the :data:`LONGEST` tests.

    ``--dist worksteal`` first hands worker i the i-th of ``workers`` contiguous slices of the collected order
    (the later ones steal from the tails of the busy ones), so the j-th longest test goes to the head of slice
    j mod ``workers``: the long tests start at once, side by side, instead of whenever their folder comes up, and
    the short ones fill in around them. Every worker computes the same order (xdist requires it)."""

    def rank(item) -> int | None:
        return next((i for i, prefix in enumerate(LONGEST) if item.nodeid.startswith(prefix)), None)

    longest = sorted((item for item in items if rank(item) is not None), key=rank)
    rest = iter([item for item in items if rank(item) is None])
    out, left = [], len(items)
    for w in range(workers):
        size = left // (workers - w)  # the scheduler's slice sizes
        heads = longest[w::workers]
        out += heads + [item for _, item in zip(range(size - len(heads)), rest, strict=False)]
        left -= size
    return out + list(rest)  # every item once: a slice too small for its heads only shifts the next ones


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

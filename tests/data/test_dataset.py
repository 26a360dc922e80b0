"""Dataset cache, split, statistics, and balanced normalised batches on real collected episodes."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import torch

from maeact.config import load_recipe
from maeact.data.dataset import (
    TaskDatasets,
    _build_cache,
    action_chunks,
    find_sources,
    resize_frames,
    split_episodes,
)
from maeact.data.hdf5 import list_episodes, read_episode
from maeact.data.normalize import STD_MIN


def _data_cfg(root, tmp_path, *extra):
    overrides = [f"data.root={root}", f"data.cache_dir={tmp_path / 'cache'}", "data.tasks=[transfer_cube,insertion]"]
    return load_recipe(None, [*overrides, *extra]).data


def test_action_chunks_and_pad_mask():
    action = torch.arange(5 * 2, dtype=torch.float32).reshape(5, 2)
    chunks, pad = action_chunks(action, 3)
    assert chunks.shape == (5, 3, 2) and pad.shape == (5, 3)
    torch.testing.assert_close(chunks[1], action[1:4])
    assert pad[3].tolist() == [False, False, True] and pad[4].tolist() == [False, True, True]
    assert (chunks[4, 1:] == 0).all()


def test_split_is_seeded_and_by_episode(tmp_path):
    files = [tmp_path / f"episode_{i}.hdf5" for i in range(10)]
    train, val = split_episodes(files, 0.2, seed=0)
    assert len(val) == 2 and len(train) == 8 and not set(train) & set(val)
    assert split_episodes(files, 0.2, seed=0) == (train, val)
    assert split_episodes(files, 0.2, seed=1) != (train, val)


def test_resize_frames():
    frames = np.full((3, 24, 32, 3), 200, dtype=np.uint8)
    out = resize_frames(frames, (12, 16))
    assert out.shape == (3, 3, 12, 16) and out.dtype == torch.uint8 and (out == 200).all()


def test_cache_rows_match_episode_files(tiny_dataset_root, tmp_path):
    data = _data_cfg(tiny_dataset_root, tmp_path)
    ds = TaskDatasets.build(data, chunk_size=10, observation="images", progress=False)
    assert ds.tasks == ["transfer_cube", "insertion"] and ds.num_train_episodes == 2
    rows = ds.rows["train"][1]  # insertion, one training episode of 400 steps
    assert len(rows) == 400 and (rows["task_id"] == 1).all()
    path = [p for p in list_episodes(tiny_dataset_root / "sim_insertion_scripted") if str(p) in _train_files(ds, 1)]
    ep = read_episode(path[0])
    np.testing.assert_array_equal(rows["qpos"].numpy(), ep.qpos)
    np.testing.assert_array_equal(rows["action"][7].numpy(), ep.action[7:17])
    np.testing.assert_array_equal(rows["images", "top"][5].permute(1, 2, 0).numpy(), ep.images["top"][5])
    # Insertion owns slots 7..20 of the concatenated object state; the cube's slots stay zero.
    assert (rows["env_state"][:, :7] == 0).all()
    np.testing.assert_array_equal(rows["env_state"][:, 7:].numpy(), ep.env_state)


def _train_files(ds, task_id):
    import json

    meta = json.loads((ds.cache / "done.json").read_text())
    return meta["episodes"][ds.tasks[task_id]]["train"]


def test_stats_come_from_the_training_split(tiny_dataset_root, tmp_path):
    ds = TaskDatasets.build(_data_cfg(tiny_dataset_root, tmp_path), chunk_size=10, observation="state", progress=False)
    qpos = torch.cat([td["qpos"] for td in ds.rows["train"]]).double()
    for task in range(2):  # pooled statistics: every task's row is the same
        torch.testing.assert_close(ds.stats.qpos_mean[task], qpos.mean(0).float())
        torch.testing.assert_close(ds.stats.qpos_std[task], qpos.std(0, unbiased=False).clamp_min(STD_MIN).float())
    assert (ds.stats.qpos_std >= STD_MIN).all()
    # Object slots: statistics over the owning task only (the cube x slot over cube rows).
    cube_x = ds.rows["train"][0]["env_state"][:, 0].double()
    assert ds.stats.env_state_mean[0].item() == pytest.approx(cube_x.mean().item(), rel=1e-5)


def test_balanced_normalised_batches_are_deterministic(tiny_dataset_root, tmp_path):
    ds = TaskDatasets.build(_data_cfg(tiny_dataset_root, tmp_path), chunk_size=10, observation="state", progress=False)
    a = next(ds.batches("train", 5, generator=torch.Generator().manual_seed(3)))
    b = next(ds.batches("train", 5, generator=torch.Generator().manual_seed(3)))
    c = next(ds.batches("train", 5, generator=torch.Generator().manual_seed(4)))
    assert (a == b).all()
    assert not torch.equal(a["action"], c["action"])
    assert a["task_id"].tolist() == [0] * 5 + [1] * 5
    assert a["action"].shape == (10, 10, 14) and a["action_is_pad"].dtype == torch.bool
    # Slots a task does not own are zero after normalisation.
    assert (a["observation", "env_state"][:5, 7:] == 0).all() and (a["observation", "env_state"][5:, :7] == 0).all()
    # Un-normalising gives back raw actions.
    raw = ds.processor.unnormalize_action(a["action"], a["task_id"])
    assert raw[:, :, 1].abs().max() < 2.0  # shoulder joint radians, not normalised units


def test_cache_is_reused_and_invalidated(tiny_dataset_root, tmp_path):
    data = _data_cfg(tiny_dataset_root, tmp_path)
    first = TaskDatasets.build(data, chunk_size=10, observation="state", progress=False)
    stamp = (first.cache / "done.json").stat().st_mtime_ns
    again = TaskDatasets.build(data, chunk_size=10, observation="state", progress=False)
    assert again.cache == first.cache and (again.cache / "done.json").stat().st_mtime_ns == stamp
    assert TaskDatasets.build(data, chunk_size=12, observation="state", progress=False).cache != first.cache
    src = list_episodes(tiny_dataset_root / "sim_transfer_cube_scripted")[0]
    st = src.stat()
    os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    try:
        assert TaskDatasets.build(data, chunk_size=10, observation="state", progress=False).cache != first.cache
    finally:
        os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns))


def test_concurrent_builds_of_one_cache_both_succeed(tiny_dataset_root, tmp_path):
    """Two study queues starting on the same data at once once crashed on each other's build folder."""
    data = _data_cfg(tiny_dataset_root, tmp_path)
    start = threading.Barrier(2)

    def build():
        start.wait()
        return TaskDatasets.build(data, chunk_size=10, observation="state", progress=False)

    with ThreadPoolExecutor(max_workers=2) as pool:
        first, second = pool.map(lambda _: build(), range(2))
    assert first.cache == second.cache and (first.cache / "done.json").is_file()
    assert torch.equal(first.rows["train"][0]["action"], second.rows["train"][0]["action"])
    assert [p.name for p in first.cache.parent.iterdir()] == [first.cache.name]  # no build folder left


def test_a_build_that_loses_the_race_keeps_the_winners_cache(tiny_dataset_root, tmp_path):
    data = _data_cfg(tiny_dataset_root, tmp_path)
    winner = TaskDatasets.build(data, chunk_size=10, observation="state", progress=False)
    stamp = (winner.cache / "done.json").stat().st_mtime_ns
    # a run that found no cache when it started finishes its own build after the winner's rename
    _build_cache(winner.cache, find_sources(data), [], None, 10, progress=False)
    assert (winner.cache / "done.json").stat().st_mtime_ns == stamp
    assert [p.name for p in winner.cache.parent.iterdir()] == [winner.cache.name]


def test_a_killed_build_is_swept_by_the_next(tiny_dataset_root, tmp_path):
    data = _data_cfg(tiny_dataset_root, tmp_path)
    first = TaskDatasets.build(data, chunk_size=10, observation="state", progress=False)
    dead = subprocess.Popen(["true"])
    dead.wait()
    leftover = first.cache.parent / f"{first.cache.name}.building-{socket.gethostname()}-{dead.pid}-x1"
    leftover.mkdir()
    shutil.rmtree(first.cache)
    TaskDatasets.build(data, chunk_size=10, observation="state", progress=False)
    assert not leftover.exists() and (first.cache / "done.json").is_file()


def test_missing_dataset_folder_error(tmp_path):
    data = _data_cfg(tmp_path / "nowhere", tmp_path)
    with pytest.raises(
        FileNotFoundError, match=r"dataset folder .*sim_transfer_cube_scripted.* does not exist; collect"
    ):
        TaskDatasets.build(data, chunk_size=10, progress=False)


def test_cache_command_lists_and_clears(tiny_dataset_root, tmp_path, capsys):
    import shutil

    from maeact.cli import main

    root = tmp_path / "data"
    shutil.copytree(tiny_dataset_root, root, ignore=shutil.ignore_patterns(".cache"))
    recipe = load_recipe(None, [f"data.root={root}", "model.observation=state", "model.chunk_size=10"])
    TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)
    assert main(["cache", "--root", str(root)]) == 0
    listed = capsys.readouterr().out
    assert "tasks ['transfer_cube'], cameras none, chunk 10" in listed and "total: 1 caches" in listed
    assert main(["cache", "--root", str(root), "--clear"]) == 0
    assert not any((root / ".cache").iterdir())

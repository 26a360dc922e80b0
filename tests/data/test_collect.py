"""Scripted collection: determinism, filtering, resume, settings mismatch, and the CLI."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest

from maeact.cli import main
from maeact.data.collect import CollectError, collect, collected
from maeact.data.hdf5 import list_episodes, read_episode
from maeact.envs.tasks import TASKS
from tests.conftest import TINY

SETTINGS = {k: v for k, v in TINY.items() if k != "progress"}
"""The tiny collection's dataset settings (what `collected` compares)."""


def _arrays(path):
    ep = read_episode(path)
    return ep.qpos, ep.action, ep.env_state, ep.images["top"]


def test_collected_episodes_are_good_and_well_formed(tiny_dataset_root):
    for task, state_dim in (("transfer_cube", 7), ("insertion", 14)):
        folder = tiny_dataset_root / f"sim_{task}_scripted"
        files = list_episodes(folder)
        assert len(files) == 2
        meta = json.loads((folder / "meta.json").read_text())
        assert meta["settings"]["task"] == task and len(meta["episodes"]) == 2
        assert all(e["success"] for e in meta["episodes"])
        ep = read_episode(files[0])
        assert len(ep) == 400 and ep.images["top"].shape == (400, 24, 32, 3)
        assert ep.env_state.shape == (400, state_dim)
        assert ep.attrs["success"] and ep.attrs["task"] == task
        # action[t] is the target at observation t: the replayed qpos follows the commanded arm joints.
        assert np.abs(ep.qpos[1:, :6] - ep.action[:-1, :6]).mean() < 0.05


def test_different_seed_different_objects(tiny_cube, tmp_path):
    collect("transfer_cube", 1, tmp_path / "s1", seed=1, **{**TINY, "cameras": ()})  # objects only: no frames
    ours = read_episode(list_episodes(tiny_cube)[0]).env_state[0]
    theirs = read_episode(list_episodes(tmp_path / "s1")[0]).env_state[0]
    assert not np.array_equal(ours, theirs)


def test_resume_skips_present_and_rewrites_corrupt(tiny_cube, tmp_path):
    folder = tmp_path / "resume"
    folder.mkdir()
    for p in list_episodes(tiny_cube):
        (folder / p.name).write_bytes(p.read_bytes())
    (folder / "meta.json").write_text((tiny_cube / "meta.json").read_text())
    assert collected("transfer_cube", 2, folder, seed=0, **SETTINGS)  # what `maeact study run` checks in-process
    assert not collected("transfer_cube", 3, folder, seed=0, **SETTINGS)  # one more episode to collect
    assert not collected("transfer_cube", 2, folder, seed=5, **SETTINGS)  # other settings: collect says so
    report = collect("transfer_cube", 2, folder, seed=0, **TINY)
    assert (report.written, report.skipped) == (0, 2)
    # A truncated file (a crash outside our atomic writes, a bad copy) is recorded again, the good one kept.
    bad = folder / "episode_1.hdf5"
    bad.write_bytes(bad.read_bytes()[:1000])
    assert not collected("transfer_cube", 2, folder, seed=0, **SETTINGS)
    report = collect("transfer_cube", 2, folder, seed=0, **TINY)
    assert (report.written, report.skipped) == (1, 1)
    assert len(list_episodes(folder)) == 2
    np.testing.assert_array_equal(_arrays(bad)[1], _arrays(tiny_cube / "episode_1.hdf5")[1])


def test_resume_reads_a_meta_written_before_attempts_recorded_their_goal(tiny_cube, tmp_path):
    folder = tmp_path / "old"
    folder.mkdir()
    for p in list_episodes(tiny_cube):
        (folder / p.name).write_bytes(p.read_bytes())
    meta = json.loads((tiny_cube / "meta.json").read_text())
    assert all(a.pop("goal") == TASKS["transfer_cube"].max_reward for a in meta["attempts"])
    (folder / "meta.json").write_text(json.dumps(meta))
    report = collect("transfer_cube", 2, folder, seed=0, **TINY)
    assert (report.written, report.skipped) == (0, 2) and report.success_rate == 1.0


def test_other_settings_in_folder_is_an_error(tiny_cube, tmp_path):
    folder = tmp_path / "mixed"
    folder.mkdir()
    for name in ("meta.json", "episode_0.hdf5"):  # (a folder without an episode takes new settings)
        shutil.copy(tiny_cube / name, folder / name)
    with pytest.raises(CollectError, match="other settings"):
        collect("transfer_cube", 2, folder, seed=5, **TINY)


def test_multisampling_is_a_dataset_setting(tiny_cube, tmp_path):
    """The fixture's ``multisample 0`` and the default 4 samples draw the same demonstration with other pixels and
    meta.json says which, so a folder is not extended with the other; a folder from before the setting existed
    reads as the scene's 4 samples."""
    msaa = tmp_path / "msaa"
    assert main(["collect", "--task", "transfer_cube", "--episodes", "1", "--out", str(msaa), "--image-size",
                 "24x32", "--no-shadows"]) == 0  # fmt: skip
    assert json.loads((msaa / "meta.json").read_text())["settings"]["multisample"] == 4
    assert json.loads((tiny_cube / "meta.json").read_text())["settings"]["multisample"] == 0
    ours, theirs = read_episode(msaa / "episode_0.hdf5"), read_episode(tiny_cube / "episode_0.hdf5")
    np.testing.assert_array_equal(ours.qpos, theirs.qpos)
    assert (np.abs(ours.images["top"].astype(int) - theirs.images["top"]).max(-1) > 10).mean() > 0.01
    with pytest.raises(CollectError, match="other settings"):
        collect("transfer_cube", 1, msaa, seed=0, **TINY)
    with pytest.raises(CollectError, match="--multisample must be >= 0"):
        collect("transfer_cube", 1, tmp_path / "bad", seed=0, **{**TINY, "multisample": -1})
    old = tmp_path / "old"
    shutil.copytree(msaa, old)
    meta = json.loads((old / "meta.json").read_text())
    del meta["settings"]["multisample"]
    (old / "meta.json").write_text(json.dumps(meta))
    report = collect("transfer_cube", 1, old, seed=0, **{**TINY, "multisample": 4})
    assert (report.written, report.skipped) == (0, 1)


def test_too_few_successes_is_a_clear_error(tmp_path):
    with pytest.raises(CollectError, match=r"only \d+/\d+ scripted transfer_cube episodes succeeded"):
        collect("transfer_cube", 3, tmp_path / "cap", seed=0, max_attempts=2, **TINY)


def test_keep_failed_records_attempts_in_order(tmp_path):
    report = collect("transfer_cube", 1, tmp_path / "kf", seed=7, keep_failed=True, **{**TINY, "cameras": ()})
    assert [a.seed for a in report.kept] == [7]
    with h5py.File(tmp_path / "kf" / "episode_0.hdf5") as f:
        assert f.attrs["episode_seed"] == 7


def test_cli_errors_are_one_line(capsys, tmp_path):
    assert main(["collect", "--task", "stack_blocks", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: unknown task 'stack_blocks'; known tasks: " + ", ".join(sorted(TASKS))
    assert main(["collect", "--task", "insertion", "--cameras", "side", "--out", str(tmp_path / "y")]) == 2
    assert "unknown camera(s) ['side']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["collect", "--task", "insertion", "--image-size", "big"])
    assert "image size must look like 480x640" in capsys.readouterr().err


def test_cli_collect(capsys, tmp_path):
    """The command collects (no camera: a state-only dataset; the image flags reach collect() in the shard and
    multisampling tests)."""
    out = tmp_path / "cli"
    assert main(["collect", "--task", "transfer_cube", "--episodes", "1", "--out", str(out), "--cameras", ""]) == 0
    assert "scripted success 1/1" in capsys.readouterr().out
    assert len(list_episodes(out)) == 1 and read_episode(list_episodes(out)[0]).images == {}


def test_shards_together_are_the_unsharded_dataset(tiny_cube, tmp_path):
    """The second of two shards, collected by the CLI into a folder holding the first (the fixture's, as shard
    0 of 2 would have written it), completes it byte for byte as the fixture's two collection workers wrote it: a
    dataset is the same for any worker count and shard split, and the same seed gives the same files."""
    shared = tmp_path / "shared"
    shared.mkdir()
    for name in ("meta.json", "episode_0.hdf5"):
        shutil.copyfile(tiny_cube / name, shared / name)
    assert main(["collect", "--task", "transfer_cube", "--episodes", "2", "--out", str(shared), "--image-size",
                 "24x32", "--no-shadows", "--multisample", "0", "--shard", "1/2"]) == 0  # fmt: skip
    names = [p.name for p in list_episodes(tiny_cube)]
    assert [p.name for p in list_episodes(shared)] == names == ["episode_0.hdf5", "episode_1.hdf5"]
    for name in names:
        assert (shared / name).read_bytes() == (tiny_cube / name).read_bytes()
    with pytest.raises(CollectError, match="--shard must be i/n"):
        collect("transfer_cube", 2, tmp_path / "bad", shard=(2, 2), **TINY)

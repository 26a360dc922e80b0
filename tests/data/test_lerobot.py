"""LeRobot datasets in and out: our export read back with pyarrow + PyAV (not our importer), a dataset written
by LeRobot 0.4.4 itself imported and trained on, the round trip, and one-line errors for bad folders."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

av = pytest.importorskip("av", reason="the lerobot extra: pip install -e '.[lerobot]'")
pq = pytest.importorskip("pyarrow.parquet")
pa = pytest.importorskip("pyarrow")

from maeact.cli import main  # noqa: E402
from maeact.data.hdf5 import list_episodes, read_episode  # noqa: E402
from maeact.data.lerobot import (  # noqa: E402
    FeatureKeys,
    LeRobotFormatError,
    export_lerobot,
    import_lerobot,
    open_lerobot,
)
from maeact.envs.robot import JOINT_NAMES  # noqa: E402
from tests.conftest import TINY_MODEL  # noqa: E402
from tests.scripts import ROOT  # noqa: E402

FIXTURE = ROOT / "tests" / "fixtures" / "lerobot_v30_transfer_cube"
"""Written by LeRobot 0.4.4's own `LeRobotDataset.create/add_frame/save_episode` (scripts/lerobot_fixture.py)."""
IMAGE_MAE = 3.0
"""Largest mean absolute pixel error (0-255) accepted after lossy video coding; measured ~1.1 at 24x32."""


def decode_all(path: Path) -> np.ndarray:
    with av.open(str(path)) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])


@pytest.fixture(scope="module")
def exported(tiny_cube, tmp_path_factory) -> Path:
    return export_lerobot(tiny_cube, tmp_path_factory.mktemp("lerobot") / "cube", progress=False)


def test_export_read_back_with_pyarrow_and_av(tiny_cube, exported):
    info = json.loads((exported / "meta" / "info.json").read_text())
    episodes = list_episodes(tiny_cube)
    assert info["codebase_version"] == "v3.0" and info["fps"] == 50
    assert info["total_episodes"] == len(episodes) and info["features"]["observation.state"]["names"] == list(
        JOINT_NAMES
    )
    frames = pq.read_table(exported / info["data_path"].format(chunk_index=0, file_index=0)).to_pydict()
    table = pq.read_table(exported / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    tasks = pq.read_table(exported / "meta" / "tasks.parquet").to_pydict()
    assert tasks["task"] == ["transfer_cube"] and tasks["task_index"] == [0]
    for i, path in enumerate(episodes):
        ep = read_episode(path)
        row = table[i]
        lo, hi = row["dataset_from_index"], row["dataset_to_index"]
        assert (row["episode_index"], row["length"], hi - lo) == (i, len(ep), len(ep))
        assert frames["episode_index"][lo:hi] == [i] * len(ep) and frames["frame_index"][lo:hi] == list(range(len(ep)))
        np.testing.assert_array_equal(np.array(frames["observation.state"][lo:hi], np.float32), ep.qpos)
        np.testing.assert_array_equal(np.array(frames["action"][lo:hi], np.float32), ep.action)
        np.testing.assert_array_equal(
            np.array(frames["observation.environment_state"][lo:hi], np.float32), ep.env_state
        )
        video = exported / info["video_path"].format(
            video_key="observation.images.top",
            chunk_index=row["videos/observation.images.top/chunk_index"],
            file_index=row["videos/observation.images.top/file_index"],
        )
        decoded = decode_all(video)
        assert decoded.shape == ep.images["top"].shape
        assert np.abs(decoded.astype(int) - ep.images["top"]).mean() < IMAGE_MAE
    stats = json.loads((exported / "meta" / "stats.json").read_text())
    qpos = np.concatenate([read_episode(p).qpos for p in episodes])
    np.testing.assert_allclose(stats["observation.state"]["mean"], qpos.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(stats["observation.state"]["std"], qpos.std(0), rtol=1e-4, atol=1e-6)
    assert stats["observation.state"]["count"] == [len(qpos)]
    assert np.array(stats["observation.images.top"]["mean"]).shape == (3, 1, 1)


def test_round_trip_is_exact_for_arrays_and_close_for_images(tiny_cube, exported, tmp_path):
    out = import_lerobot(exported, "transfer_cube", tmp_path / "sim_transfer_cube_scripted", progress=False)
    for a_path, b_path in zip(list_episodes(tiny_cube), list_episodes(out), strict=True):
        a, b = read_episode(a_path), read_episode(b_path)
        for name in ("qpos", "qvel", "action", "env_state"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert np.abs(a.images["top"].astype(int) - b.images["top"]).mean() < IMAGE_MAE
        assert b.attrs["task"] == "transfer_cube" and b.attrs["qvel_source"] == "observation.velocity"
    meta = json.loads((out / "meta.json").read_text())
    assert meta["settings"]["cameras"] == ["top"] and meta["settings"]["image_size"] == [24, 32]
    # Resumable: a second run skips what is there; a deleted file comes back identical.
    first = (out / "episode_1.hdf5").read_bytes()
    (out / "episode_1.hdf5").unlink()
    kept = (out / "episode_0.hdf5").stat().st_mtime_ns
    import_lerobot(exported, "transfer_cube", out, progress=False)
    assert (out / "episode_0.hdf5").stat().st_mtime_ns == kept  # already imported: not rewritten
    assert (
        read_episode(out / "episode_1.hdf5").qpos.tobytes() == read_episode(tiny_cube / "episode_1.hdf5").qpos.tobytes()
    )
    assert len(first) > 0 and len(list_episodes(out)) == 2


def test_dataset_written_by_lerobot_imports_and_trains(tmp_path, capsys):
    """The fixture is LeRobot's own output: concatenated episodes in one data file and one mp4 per camera,
    tasks as a pandas index, no velocity and no environment state (so: a state-free image policy)."""
    source = open_lerobot(FIXTURE)
    assert source.info["codebase_version"] == "v3.0" and len(source.episodes) == 2
    expected = json.loads((FIXTURE.parent / "lerobot_v30_transfer_cube.expected.json").read_text())
    out = tmp_path / "data" / "sim_transfer_cube_scripted"
    assert main(["import-lerobot", str(FIXTURE), "--task", "transfer_cube", "--out", str(out)]) == 0
    assert "imported into" in capsys.readouterr().out
    files = list_episodes(out)
    assert len(files) == 2
    for i, path in enumerate(files):
        ep = read_episode(path)
        n = expected["lengths"][i]
        t = np.arange(n, dtype=np.float32)[:, None]
        np.testing.assert_allclose(
            ep.qpos, expected["state_scale"] * (i + 1) * np.sin(t / 10 + np.arange(14)), atol=1e-6
        )
        np.testing.assert_allclose(ep.action, ep.qpos + expected["action_offset"], atol=1e-6)
        assert ep.attrs["qvel_source"] == "finite_difference" and ep.env_state is None
        # Frame k of episode i is a flat colour (k * 5 + i * 40) per channel: decoded within codec error.
        colour = (np.arange(n) * 5 + i * 40)[:, None, None, None] + np.array(expected["channel_offsets"])
        assert np.abs(ep.images["top"].astype(int) - np.clip(colour, 0, 255)).mean() < IMAGE_MAE
    from maeact.cli import run_train_cli

    run = tmp_path / "run"
    code = run_train_cli(["recipe=mini/act_separate_transfer_cube", *TINY_MODEL, f"data.root={out.parent}",
                          f"data.cache_dir={tmp_path / 'cache'}", "model.observation=images", "data.cameras=[top]",
                          "train.steps=3", "train.val_every=3", "train.device=cpu",
                          "train.num_threads=1", f"out={run}"])  # fmt: skip
    assert code == 0 and (run / "last.pt").is_file()


def test_bad_folders_are_one_line_errors(exported, tmp_path, capsys):
    def error(*args: str) -> str:
        assert main(["import-lerobot", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]  # below any progress bar
        assert err.startswith("error: ")
        return err

    out = str(tmp_path / "out")
    assert "no meta/info.json" in error(str(tmp_path / "nowhere"), "--task", "transfer_cube", "--out", out)
    assert "unknown task 'stack_blocks'" in error(str(exported), "--task", "stack_blocks", "--out", out)
    assert "no feature 'observation.joints'" in error(str(exported), "--task", "transfer_cube", "--out", out,
                                                      "--state-key", "observation.joints")  # fmt: skip
    assert "has 7 numbers a frame, task 'insertion' has 14" in error(str(exported), "--task", "insertion", "--out", out)
    assert "no image/video feature" in error(str(exported), "--task", "transfer_cube", "--out", out,
                                             "--camera", "top=observation.images.wrist")  # fmt: skip

    def variant(name: str, **changes) -> str:
        copy = tmp_path / name
        shutil.copytree(exported, copy)
        info = json.loads((copy / "meta" / "info.json").read_text())
        info.update(changes)
        (copy / "meta" / "info.json").write_text(json.dumps(info))
        return str(copy)

    assert "recorded at 30 fps" in error(variant("fps30", fps=30), "--task", "transfer_cube", "--out", out)
    assert "LeRobot format v2.1" in error(
        variant("v21", codebase_version="v2.1"), "--task", "transfer_cube", "--out", out
    )
    state = json.loads((exported / "meta" / "info.json").read_text())["features"]["observation.state"]
    wrong = variant("wide", features={**json.loads((exported / "meta" / "info.json").read_text())["features"],
                                      "observation.state": {**state, "shape": [16]}})  # fmt: skip
    assert "has shape (16,), expected (14,)" in error(wrong, "--task", "transfer_cube", "--out", out)
    truncated = variant("truncated")
    video = next(Path(truncated).glob("videos/*/chunk-000/file-001.mp4"))
    video.write_bytes(video.read_bytes()[: video.stat().st_size // 3])
    err = error(truncated, "--task", "transfer_cube", "--out", str(tmp_path / "out_t"))
    assert "file-001.mp4" in err
    multi = Path(variant("multi"))
    tasks = pq.read_table(multi / "meta" / "tasks.parquet")
    two = pa.table({"task_index": [0, 1], "task": ["transfer_cube", "other"]})
    pq.write_table(two.replace_schema_metadata(tasks.schema.metadata), multi / "meta" / "tasks.parquet")
    with pytest.raises(LeRobotFormatError, match=r"holds 2 tasks \['transfer_cube', 'other'\]; choose one"):
        import_lerobot(multi, "transfer_cube_mirror", tmp_path / "m", keys=FeatureKeys(env_state="absent"))


def test_export_refuses_a_non_empty_folder_and_leaves_nothing_on_failure(tiny_cube, tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("mine")
    assert main(["export-lerobot", str(tiny_cube), "--out", str(taken)]) == 2
    assert "already exists and is not empty" in capsys.readouterr().err
    assert (taken / "keep.txt").read_text() == "mine"
    assert main(["export-lerobot", str(tmp_path / "none"), "--out", str(tmp_path / "x")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not list(tmp_path.glob(".*partial"))

"""Rerun recordings: what is written is read back (entities, step counts, values, metadata, blueprint), the file
appears atomically, and bad input gets a one-line error."""

from __future__ import annotations

import doctest
import io
import shutil
from datetime import timedelta

import numpy as np
import pytest
from PIL import Image as PILImage

from maeact.data.hdf5 import Episode, EpisodeFileError, episode_path, read_episode, write_episode
from maeact.envs.robot import CONTROL_DT
from maeact.recording import (
    JOINT_NAMES,
    EpisodeRecorder,
    Recording,
    reader,
    record_dataset_episode,
    run_view,
    view,
    writer,
)

T, H, W = 12, 24, 32


def _episode(t: int = T, seed: int = 0, cameras: tuple[str, ...] = ("top", "angle")) -> Episode:
    rng = np.random.default_rng(seed)
    return Episode(
        qpos=rng.normal(size=(t, 14)).astype(np.float32),
        qvel=rng.normal(size=(t, 14)).astype(np.float32),
        action=rng.normal(size=(t, 14)).astype(np.float32),
        images={c: rng.integers(0, 255, size=(t, H, W, 3), dtype=np.uint8) for c in cameras},
        attrs={"task": "transfer_cube", "episode_seed": seed, "success": True},
    )


@pytest.fixture
def dataset(tmp_path):
    folder = tmp_path / "sim_transfer_cube_scripted"
    for i in range(3):
        write_episode(episode_path(folder, i), _episode(seed=i))
    return folder


def test_dataset_episode_round_trip(tmp_path):
    ep = _episode()
    out = record_dataset_episode(ep, tmp_path / "ep.rrd")
    rec = Recording(out)
    rows = rec.entities()
    expected = {f"episode_0/{g}/{j}" for g in ("qpos", "action") for j in JOINT_NAMES}
    expected |= {"episode_0/camera/top", "episode_0/camera/angle"}
    assert set(rows) == expected
    assert set(rows.values()) == {T}
    steps, values = rec.scalars("episode_0/qpos/left_elbow")
    np.testing.assert_array_equal(steps, np.arange(T))
    np.testing.assert_array_equal(values, ep.qpos[:, JOINT_NAMES.index("left_elbow")])
    np.testing.assert_array_equal(rec.scalars("episode_0/action/right_gripper")[1], ep.action[:, 13])
    _, sim_time = rec.column("episode_0/qpos/left_waist", "sim_time")
    assert sim_time[5] == timedelta(seconds=5 * CONTROL_DT)
    assert rec.metadata(0) == {"task": "transfer_cube", "episode_seed": 0, "success": True}


@pytest.mark.parametrize("quality", [None, 90])
def test_frames_round_trip(tmp_path, quality):
    """Raw frames come back bit-exact; JPEG frames decode to the right size, close to the original."""
    ep = _episode(cameras=("top",))
    ep.images["top"][:] = np.linspace(0, 255, W, dtype=np.uint8)[None, None, :, None]  # smooth: JPEG-friendly
    rec = Recording(record_dataset_episode(ep, tmp_path / "ep.rrd", jpeg_quality=quality))
    component = "Image:buffer" if quality is None else "EncodedImage:blob"
    steps, blobs = rec.column("episode_0/camera/top", component)
    assert steps.tolist() == list(range(T))
    data = bytes(blobs[3][0])
    if quality is None:
        frame = np.frombuffer(data, np.uint8).reshape(H, W, 3)
        np.testing.assert_array_equal(frame, ep.images["top"][3])
    else:
        frame = np.asarray(PILImage.open(io.BytesIO(data)))
        assert frame.shape == (H, W, 3)
        assert np.abs(frame.astype(int) - ep.images["top"][3]).mean() < 4


def test_rollouts_two_episodes(tmp_path):
    """Per-step logging: chunks, task probabilities, reward and success per episode; layout in the blueprint."""
    rng = np.random.default_rng(1)
    chunks = rng.normal(size=(T, 4, 14)).astype(np.float32)
    out = tmp_path / "rollouts.rrd"
    with EpisodeRecorder(out) as rec:
        for k, n in enumerate((T, 7)):
            assert rec.begin_episode(task="insertion", seed=k) == k
            for t in range(n):
                rec.log_step(
                    t,
                    qpos=np.full(14, t, np.float32),
                    action=np.zeros(14),
                    images={"top": np.zeros((3, H, W), np.uint8)},  # the env's (3, H, W) layout
                    action_chunk=chunks[t],
                    task_probs={"transfer_cube": 0.1 * k, "insertion": 1 - 0.1 * k},
                    reward=t // 4,
                    success=t >= n - 2,
                )
            rec.end_episode(success=k == 0)
    back = Recording(out)
    rows = back.entities()
    assert back.episodes() == [0, 1]
    for k, n in enumerate((T, 7)):
        for name in ("task_probs/insertion", "task_probs/transfer_cube", "reward", "success", "camera/top"):
            assert rows[f"episode_{k}/{name}"] == n
        assert all(rows[f"episode_{k}/action_chunk/{j}"] == n for j in JOINT_NAMES)
    steps, probs = back.task_probs(1)
    assert steps.tolist() == list(range(7))
    np.testing.assert_allclose(probs["insertion"], 0.9)
    np.testing.assert_allclose(probs["transfer_cube"], 0.1)
    np.testing.assert_array_equal(back.action_chunk(0, 5), chunks[5])
    assert back.scalars("episode_0/qpos/left_waist")[1].tolist() == list(range(T))
    assert back.scalars("episode_1/success")[1].tolist() == [0, 0, 0, 0, 0, 1, 1]
    assert back.metadata(0) == {"task": "insertion", "seed": 0, "success": True}
    assert back.metadata(1)["success"] is False
    names = set(back.blueprint_names())
    assert {"episode 0", "episode 1", "top", "qpos vs action", "predicted chunk", "task probabilities"} <= names


def test_run_view_folder(dataset):
    out = run_view(dataset, None, episodes=2, cameras=["top"])
    assert out == dataset / "episodes.rrd"
    rec = Recording(out)
    assert rec.episodes() == [0, 1]
    rows = rec.entities()
    assert rows["episode_1/camera/top"] == T and "episode_0/camera/angle" not in rows
    assert rec.metadata(1)["source"] == "episode_1.hdf5"
    assert {"episode 0", "episode 1", "top", "left_waist"} <= set(rec.blueprint_names())


def test_run_view_real_episode(tiny_cube, tmp_path):
    """One scripted demonstration as collected (the fixture's), viewed through the file path (default output next
    to it)."""
    path = tmp_path / "episode_0.hdf5"
    shutil.copy(tiny_cube / "episode_0.hdf5", path)
    out = run_view(path, None, None, None)
    assert out == path.with_suffix(".rrd")
    rec = Recording(out)
    ep = read_episode(path)
    assert rec.entities()["episode_0/camera/top"] == len(ep) == rec.entities()["episode_0/qpos/right_elbow"]
    np.testing.assert_array_equal(rec.scalars("episode_0/qpos/right_elbow")[1][:5], ep.qpos[:5, 9])
    assert rec.metadata(0)["task"] == "transfer_cube"


def test_atomic_write(tmp_path):
    out = tmp_path / "r.rrd"
    rec = EpisodeRecorder(out)
    rec.log_episode(_episode(t=3))
    assert not out.exists()  # only a temp file while recording
    rec.close()
    assert [p.name for p in tmp_path.iterdir()] == ["r.rrd"]
    assert rec.close() == out  # idempotent

    out.write_bytes(b"old")
    with pytest.raises(KeyError), EpisodeRecorder(out) as rec:
        rec.log_episode(_episode(t=3))
        raise KeyError("crash mid-evaluation")
    assert out.read_bytes() == b"old"  # an aborted recording never replaces the file
    assert [p.name for p in tmp_path.iterdir()] == ["r.rrd"]


def test_two_recorders_coexist(tmp_path):
    with EpisodeRecorder(tmp_path / "a.rrd") as a, EpisodeRecorder(tmp_path / "b.rrd") as b:
        a.begin_episode()
        b.begin_episode()
        for t in range(4):
            a.log_step(t, qpos=np.ones(14))
            b.log_step(t, qpos=np.zeros(14))
            b.log_step(t + 4, qpos=np.zeros(14))
    assert Recording(tmp_path / "a.rrd").entities()["episode_0/qpos/left_waist"] == 4
    assert Recording(tmp_path / "b.rrd").scalars("episode_0/qpos/left_waist")[1].tolist() == [0.0] * 8


def test_errors(tmp_path, dataset):
    with pytest.raises(FileNotFoundError, match=r"missing.*does not exist"):
        run_view(tmp_path / "missing", None, None, None)
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ValueError, match=r"notes.txt is not an episode file"):
        run_view(tmp_path / "notes.txt", None, None, None)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"holds no episode_<i>\.hdf5 files"):
        run_view(tmp_path / "empty", None, None, None)
    with pytest.raises(ValueError, match="--episodes must be >= 1"):
        run_view(dataset, None, 0, None)
    with pytest.raises(EpisodeFileError, match=r"no images for camera\(s\) \['front'\]"):
        run_view(dataset, tmp_path / "x.rrd", None, ["front"])
    assert not (tmp_path / "x.rrd").exists()
    with pytest.raises(FileNotFoundError, match=r"recording .* does not exist"):
        Recording(tmp_path / "none.rrd")
    with EpisodeRecorder(tmp_path / "e.rrd") as rec:
        with pytest.raises(RuntimeError, match="call begin_episode"):
            rec.log_step(0, qpos=np.zeros(14))
        rec.begin_episode()
        with pytest.raises(ValueError, match="qpos must have 14 values"):
            rec.log_step(0, qpos=np.zeros(7))
        with pytest.raises(ValueError, match=r"action_chunk must have shape \(C, 14\)"):
            rec.log_step(0, qpos=np.zeros(14), action_chunk=np.zeros((4, 7)))
        with pytest.raises(ValueError, match="camera frame must be"):
            rec.log_step(0, qpos=np.zeros(14), images={"top": np.zeros((H, W), np.uint8)})
    assert Recording(tmp_path / "e.rrd").entities() == {}  # a rejected step logs nothing


def test_docstring_examples():
    results = [doctest.testmod(m, optionflags=doctest.ELLIPSIS) for m in (writer, reader, view)]
    assert sum(r.attempted for r in results) > 0 and sum(r.failed for r in results) == 0

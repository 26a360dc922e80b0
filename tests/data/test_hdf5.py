"""ACT episode files: round trip, the reference layout, and clear errors on bad files."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from maeact.data.hdf5 import Episode, EpisodeFileError, list_episodes, read_episode, write_episode


def _episode(t: int = 5, h: int = 6, w: int = 8) -> Episode:
    rng = np.random.default_rng(0)
    return Episode(
        qpos=rng.normal(size=(t, 14)).astype(np.float32),
        qvel=rng.normal(size=(t, 14)).astype(np.float32),
        action=rng.normal(size=(t, 14)).astype(np.float32),
        images={"top": rng.integers(0, 255, size=(t, h, w, 3), dtype=np.uint8)},
        env_state=rng.normal(size=(t, 7)).astype(np.float32),
        attrs={"task": "transfer_cube", "episode_seed": 3},
    )


@pytest.mark.parametrize("compression", [None, "gzip"])
def test_round_trip(tmp_path, compression):
    ep = _episode()
    path = tmp_path / "episode_0.hdf5"
    write_episode(path, ep, compression=compression)
    back = read_episode(path)
    for name in ("qpos", "qvel", "action", "env_state"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ep, name))
    np.testing.assert_array_equal(back.images["top"], ep.images["top"])
    assert back.attrs["sim"] and back.attrs["task"] == "transfer_cube" and back.attrs["episode_seed"] == 3
    with h5py.File(path) as f:  # the reference layout: one frame per chunk
        assert f["observations/images/top"].chunks == (1, 6, 8, 3)
    assert not list(tmp_path.glob("*.tmp"))  # atomic write leaves no temp file


def test_reads_reference_layout(tmp_path):
    """A file as the ACT scripts wrote it: no env_state, no attributes but `sim`."""
    path = tmp_path / "episode_7.hdf5"
    with h5py.File(path, "w") as f:
        f.attrs["sim"] = True
        obs = f.create_group("observations")
        obs.create_dataset("qpos", data=np.zeros((4, 14), np.float32))
        obs.create_dataset("qvel", data=np.zeros((4, 14), np.float32))
        obs.create_group("images").create_dataset("top", data=np.zeros((4, 6, 8, 3), np.uint8), chunks=(1, 6, 8, 3))
        f.create_dataset("action", data=np.ones((4, 14), np.float32))
    ep = read_episode(path)
    assert len(ep) == 4 and ep.env_state is None and ep.images["top"].shape == (4, 6, 8, 3)
    assert list_episodes(tmp_path) == [path]


def test_truncated_file_error(tmp_path):
    path = tmp_path / "episode_0.hdf5"
    write_episode(path, _episode())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(EpisodeFileError, match="truncated or corrupt"):
        read_episode(path)


def test_not_hdf5_error(tmp_path):
    path = tmp_path / "episode_0.hdf5"
    path.write_text("hello")
    with pytest.raises(EpisodeFileError, match=r"episode_0.hdf5: cannot be opened as HDF5"):
        read_episode(path)


def test_missing_key_error(tmp_path):
    path = tmp_path / "episode_0.hdf5"
    write_episode(path, _episode())
    with h5py.File(path, "a") as f:
        del f["action"]
    with pytest.raises(EpisodeFileError, match=r"missing key '/action'"):
        read_episode(path)


def test_wrong_shape_error(tmp_path):
    path = tmp_path / "episode_0.hdf5"
    ep = _episode()
    ep.qpos = ep.qpos[:, :10]
    write_episode(path, ep)
    with pytest.raises(EpisodeFileError, match=r"'/observations/qpos' has shape \(5, 10\), expected \(5, 14\)"):
        read_episode(path)


def test_missing_camera_error(tmp_path):
    path = tmp_path / "episode_0.hdf5"
    write_episode(path, _episode())
    with pytest.raises(EpisodeFileError, match=r"no images for camera\(s\) \['angle'\]"):
        read_episode(path, cameras=["angle"])


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_episode(tmp_path / "episode_0.hdf5")
    with pytest.raises(FileNotFoundError, match="maeact collect"):
        list_episodes(tmp_path / "nope")


def test_list_episodes_orders_numerically(tmp_path):
    for i in (10, 2, 1):
        write_episode(tmp_path / f"episode_{i}.hdf5", _episode(t=2))
    (tmp_path / "notes.txt").write_text("x")
    assert [p.name for p in list_episodes(tmp_path)] == ["episode_1.hdf5", "episode_2.hdf5", "episode_10.hdf5"]

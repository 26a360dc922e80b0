"""The LeRobotDataset v3.0 layout: path templates, feature names, and the reader of a folder's metadata.

Feature keys follow LeRobot's conventions: ``observation.state`` (our qpos), ``action``,
``observation.velocity`` (qvel), ``observation.environment_state`` (the object poses the state-only policy
reads) and ``observation.images.<camera>``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from maeact.envs.robot import CONTROL_DT

CODEBASE_VERSION = "v3.0"
FPS = round(1 / CONTROL_DT)
CHUNKS_SIZE = 1000
"""Files per chunk folder (LeRobot's default)."""
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
TASKS_PATH = "meta/tasks.parquet"
IMAGE_PREFIX = "observation.images."


class LeRobotFormatError(ValueError):
    """A folder that is not a LeRobot dataset this project can read; the message names the problem and the fix."""


def require_backends():
    """(av, pyarrow, pyarrow.parquet), or a one-line error naming the extra to install."""
    try:
        import av
        import pyarrow
        import pyarrow.parquet
    except ModuleNotFoundError as e:
        raise RuntimeError(
            f'LeRobot import/export needs {e.name}; install the extra: pip install -e ".[lerobot]"'
        ) from None
    os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its whole configuration per file otherwise
    return av, pyarrow, pyarrow.parquet


def chunk_file(index: int) -> dict[str, int]:
    """Chunk and file index of the `index`-th file of a kind."""
    return {"chunk_index": index // CHUNKS_SIZE, "file_index": index % CHUNKS_SIZE}


@dataclass
class LeRobotSource:
    """An opened LeRobot dataset: its info, episode table and task strings, validated."""

    root: Path
    info: dict
    episodes: list[dict]
    tasks: list[str]

    @property
    def features(self) -> dict[str, dict]:
        return self.info["features"]


def read_table(pq, path: Path, what: str):
    """A parquet table, or a one-line error naming the file."""
    try:
        return pq.read_table(path)
    except Exception as e:  # pyarrow raises several types for a bad file
        raise LeRobotFormatError(
            f"{path}: cannot read the {what} ({e.__class__.__name__}: {e}); "
            "the dataset is incomplete or corrupt: re-export or re-download it"
        ) from None


def open_lerobot(root: str | Path) -> LeRobotSource:
    """Read and check a LeRobot dataset folder's metadata (v3.0; 50 fps)."""
    _, _, pq = require_backends()
    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not info_path.is_file():
        raise FileNotFoundError(
            f"{root}: no meta/info.json, not a LeRobot dataset folder "
            "(download one with `hf download <repo> --repo-type dataset --local-dir <folder>`)"
        )
    try:
        info = json.loads(info_path.read_text())
    except json.JSONDecodeError as e:
        raise LeRobotFormatError(f"{info_path}: not valid JSON ({e}); re-download the dataset") from None
    version = str(info.get("codebase_version", "?"))
    if not version.startswith("v3."):
        raise LeRobotFormatError(
            f"{root}: LeRobot format {version}, this reader takes v3.x; convert it with LeRobot's "
            "`python -m lerobot.datasets.v30.convert_dataset_v21_to_v30`"
        )
    fps = info.get("fps")
    if fps != FPS:
        raise LeRobotFormatError(
            f"{root}: recorded at {fps} fps, the ALOHA tasks run at {FPS} Hz control; this importer "
            f"does not resample: record (or resample with your own tool) at {FPS} fps"
        )
    episode_files = sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    if not episode_files:
        raise LeRobotFormatError(f"{root}: no meta/episodes/chunk-*/file-*.parquet; the dataset is incomplete")
    episodes = sorted(
        (row for f in episode_files for row in read_table(pq, f, "episode table").to_pylist()),
        key=lambda r: r["episode_index"],
    )
    tasks_table = read_table(pq, root / TASKS_PATH, "task table").to_pydict()
    name_column = "task" if "task" in tasks_table else "__index_level_0__"
    order = np.argsort(tasks_table["task_index"])
    tasks = [str(tasks_table[name_column][i]) for i in order]
    return LeRobotSource(root, info, episodes, tasks)

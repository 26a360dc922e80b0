"""A LeRobotDataset (v3.0, 50 fps, 14-D ALOHA state and action) -> ``episode_<i>.hdf5`` files + ``meta.json``,
ready for ``maeact train`` as the dataset of one registry task.

qvel comes from the velocity feature when the dataset has one, else from finite differences of the state (the
file's ``qvel_source`` attribute says which; no policy reads qvel). Object poses come from the environment-state
feature when present (the state-only policy needs them: 7 numbers per object of the task). Each episode is
written atomically and skipped when already imported, so an interrupted import resumes.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from maeact.data.atomic import write_json
from maeact.data.hdf5 import Episode, EpisodeFileError, episode_path, list_episodes, read_episode, write_episode
from maeact.data.lerobot.layout import (
    DATA_PATH,
    FPS,
    IMAGE_PREFIX,
    LeRobotFormatError,
    LeRobotSource,
    open_lerobot,
    read_table,
    require_backends,
)
from maeact.data.progress import progress_bar
from maeact.envs.render import DEFAULT_MULTISAMPLE
from maeact.envs.robot import ACTION_DIM, CONTROL_DT
from maeact.envs.tasks import get_task


@dataclass(frozen=True)
class FeatureKeys:
    """Which LeRobot feature holds each of our arrays (defaults: LeRobot's conventional names)."""

    state: str = "observation.state"
    action: str = "action"
    velocity: str = "observation.velocity"
    env_state: str = "observation.environment_state"
    cameras: Mapping[str, str] = field(default_factory=dict)
    """Our camera name -> LeRobot image/video key (default: every ``observation.images.<cam>`` as ``<cam>``)."""


def import_lerobot(
    folder: str | Path,
    task: str,
    out: str | Path,
    *,
    keys: FeatureKeys = FeatureKeys(),
    task_text: str | None = None,
    episodes: int | None = None,
    progress: bool = True,
) -> Path:
    """Convert the LeRobot dataset at `folder` into the episode folder `out` for registry task `task`.

    Args:
        task_text: import only the episodes of this task string (needed when the dataset holds several tasks
            and none is called `task`).
        episodes: import the first K (selected) episodes only.
    """
    av, _, pq = require_backends()
    plan = _ImportPlan.make(open_lerobot(folder), task, keys)
    selected = _select_episodes(plan.source, task, task_text)[:episodes]
    if not selected:
        raise LeRobotFormatError(f"{plan.source.root}: no episodes to import")
    out = Path(out)
    existing = _existing_imports(out, plan.source.root)
    reader = _EpisodeReader(av, pq, plan)
    with progress_bar(len(selected), f"import {task}", "episode", progress) as bar:
        for i, row in enumerate(selected):
            path = episode_path(out, i)
            if existing.get(path) != row["episode_index"]:
                write_episode(path, reader.episode(row))
            bar.update(1)
    write_json(out / "meta.json", plan.meta(len(selected)))
    return out


@dataclass(frozen=True)
class _ImportPlan:
    """The checked mapping from a dataset's features to an episode of `task`."""

    source: LeRobotSource
    task: str
    keys: FeatureKeys
    cameras: Mapping[str, str]
    has_velocity: bool
    has_env_state: bool

    @classmethod
    def make(cls, source: LeRobotSource, task: str, keys: FeatureKeys) -> _ImportPlan:
        spec = get_task(task)
        _check_vector(source, keys.state, ACTION_DIM, "--state-key")
        _check_vector(source, keys.action, ACTION_DIM, "--action-key")
        has_velocity = keys.velocity in source.features
        if has_velocity:
            _check_vector(source, keys.velocity, ACTION_DIM, "--velocity-key")
        has_env_state = keys.env_state in source.features
        if has_env_state:
            width = _check_vector(source, keys.env_state, None, "--env-state-key")
            if width != spec.env_state_dim:
                raise LeRobotFormatError(
                    f"{source.root}: {keys.env_state!r} has {width} numbers a frame, task {task!r} has "
                    f"{spec.env_state_dim} (7 per object: {', '.join(spec.objects)}); check --task"
                )
        return cls(source, task, keys, _camera_keys(source, keys), has_velocity, has_env_state)

    @property
    def columns(self) -> list[str]:
        """The data-file columns an episode needs (videos live in their own files)."""
        k = self.keys
        cols = [k.state, k.action] + [k.velocity] * self.has_velocity + [k.env_state] * self.has_env_state
        return cols + [key for key in self.cameras.values() if self.source.features[key]["dtype"] == "image"]

    def meta(self, n: int) -> dict[str, Any]:
        """meta.json as `maeact collect` writes it (the render settings of outside data are unknown: the image
        size is the dataset's, shadows the collector's default), plus where the episodes came from."""
        sizes = {tuple(self.source.features[key]["shape"][:2]) for key in self.cameras.values()}
        size = list(sizes.pop()) if len(sizes) == 1 else [480, 640]
        info = self.source.info
        return {
            "settings": {
                "task": self.task,
                "seed": None,
                "image_size": size,
                "cameras": list(self.cameras),
                "shadows": True,
                "compression": "gzip",
                "multisample": DEFAULT_MULTISAMPLE,
            },
            "source": {
                "lerobot": str(self.source.root.resolve()),
                "codebase_version": info.get("codebase_version"),
                "robot_type": info.get("robot_type"),
                "camera_keys": dict(self.cameras),
                "episodes": n,
            },
        }


def _check_vector(source: LeRobotSource, key: str, width: int | None, flag: str) -> int:
    ft = source.features.get(key)
    if ft is None:
        numeric = [k for k, v in source.features.items() if v["dtype"] in ("float32", "float64")]
        raise LeRobotFormatError(
            f"{source.root}: no feature {key!r} (numeric features: {numeric}); name the right one with {flag}"
        )
    shape = list(ft["shape"])
    if len(shape) != 1 or (width is not None and shape[0] != width):
        want = f"({width},)" if width is not None else "(S,)"
        raise LeRobotFormatError(
            f"{source.root}: feature {key!r} has shape {tuple(shape)}, expected {want} (the 14 joints of the two "
            f"ViperX arms); name the right one with {flag}"
        )
    return shape[0]


def _camera_keys(source: LeRobotSource, keys: FeatureKeys) -> dict[str, str]:
    visual = {k: v for k, v in source.features.items() if v["dtype"] in ("video", "image")}
    if keys.cameras:
        missing = [k for k in keys.cameras.values() if k not in visual]
        if missing:
            raise LeRobotFormatError(
                f"{source.root}: no image/video feature {missing} (has {sorted(visual)}); fix --camera NAME=KEY"
            )
        return dict(keys.cameras)
    return {k.removeprefix(IMAGE_PREFIX): k for k in visual if k.startswith(IMAGE_PREFIX)}


def _select_episodes(source: LeRobotSource, task: str, task_text: str | None) -> list[dict]:
    """Every episode when the dataset has one task string; else those of `task_text` (or of the registry
    name `task` when it is one of the strings)."""
    wanted = task_text if task_text is not None else (task if task in source.tasks else None)
    if wanted is None:
        if len(source.tasks) > 1:
            raise LeRobotFormatError(
                f"{source.root}: holds {len(source.tasks)} tasks {source.tasks}; choose one with --lerobot-task TEXT"
            )
        return source.episodes
    if wanted not in source.tasks:
        raise LeRobotFormatError(f"{source.root}: no task {wanted!r}; its tasks: {source.tasks}")
    return [ep for ep in source.episodes if wanted in ep["tasks"]]


class _EpisodeReader:
    """One episode's arrays and frames out of the (possibly shared) data and video files."""

    def __init__(self, av, pq, plan: _ImportPlan):
        self.av, self.pq, self.plan = av, pq, plan
        self._table: tuple[Path, dict[str, list]] | None = None  # the last data file read (they can be large)

    def episode(self, row: dict) -> Episode:
        plan, keys = self.plan, self.plan.keys
        data = self._rows(row)
        qpos = np.asarray(data[keys.state], dtype=np.float32)
        if plan.has_velocity:
            qvel = np.asarray(data[keys.velocity], dtype=np.float32)
        else:
            qvel = np.gradient(qpos, CONTROL_DT, axis=0).astype(np.float32)
        images = {}
        for cam, key in plan.cameras.items():
            if plan.source.features[key]["dtype"] == "image":
                images[cam] = _decode_images(data[key])
            else:
                loc = {"chunk_index": row[f"videos/{key}/chunk_index"], "file_index": row[f"videos/{key}/file_index"]}
                video = plan.source.root / plan.source.info["video_path"].format(video_key=key, **loc)
                images[cam] = self._video(video, float(row[f"videos/{key}/from_timestamp"]), row["length"])
        attrs = {
            "task": plan.task,
            "lerobot_root": str(plan.source.root.resolve()),
            "lerobot_episode": row["episode_index"],
            "qvel_source": keys.velocity if plan.has_velocity else "finite_difference",
        }
        env_state = np.asarray(data[keys.env_state], dtype=np.float32) if plan.has_env_state else None
        action = np.asarray(data[keys.action], dtype=np.float32)
        return Episode(qpos=qpos, qvel=qvel, action=action, images=images, env_state=env_state, attrs=attrs)

    def _rows(self, row: dict) -> dict[str, list]:
        """The data-file rows of one episode, ordered by frame index."""
        source = self.plan.source
        loc = {"chunk_index": row["data/chunk_index"], "file_index": row["data/file_index"]}
        path = source.root / source.info.get("data_path", DATA_PATH).format(**loc)
        if self._table is None or self._table[0] != path:
            if not path.is_file():
                raise LeRobotFormatError(f"{path}: data file missing; the dataset is incomplete: re-download it")
            table = read_table(self.pq, path, "frames")
            missing = [c for c in self.plan.columns if c not in table.column_names]
            if missing:
                raise LeRobotFormatError(f"{path}: no column(s) {missing} although meta/info.json lists them")
            self._table = (path, table.select([*self.plan.columns, "episode_index", "frame_index"]).to_pydict())
        table = self._table[1]
        idx = [i for i, e in enumerate(table["episode_index"]) if e == row["episode_index"]]
        idx.sort(key=lambda i: table["frame_index"][i])
        if len(idx) != row["length"]:
            raise LeRobotFormatError(
                f"{path}: episode {row['episode_index']} has {len(idx)} frames, its table says {row['length']}; "
                "the dataset is inconsistent: re-export it"
            )
        return {c: [table[c][i] for i in idx] for c in self.plan.columns}

    def _video(self, path: Path, start_s: float, length: int) -> np.ndarray:
        """`length` frames from `start_s` on: seek to the episode's start, decode its frames."""
        if not path.is_file():
            raise LeRobotFormatError(f"{path}: video file missing; the dataset is incomplete: re-download it")
        half_frame = 0.5 / FPS
        frames: list[np.ndarray] = []
        try:
            with self.av.open(str(path)) as container:
                stream = container.streams.video[0]
                if start_s > 0:
                    container.seek(int((start_s - half_frame) / stream.time_base), stream=stream, backward=True)
                for frame in container.decode(stream):
                    t = float(frame.pts * stream.time_base) if frame.pts is not None else math.inf
                    if t >= start_s - half_frame:
                        frames.append(frame.to_ndarray(format="rgb24"))
                        if len(frames) == length:
                            break
        except self.av.FFmpegError as e:
            raise LeRobotFormatError(
                f"{path}: cannot decode the video ({e.__class__.__name__}); the file is truncated or corrupt: "
                "re-download the dataset"
            ) from None
        if len(frames) < length:
            raise LeRobotFormatError(
                f"{path}: holds {len(frames)} frames from {start_s:.3f} s, the episode needs {length}; the video is "
                "truncated: re-download the dataset"
            )
        return np.stack(frames)


def _decode_images(cells: Sequence[dict]) -> np.ndarray:
    """An ``image`` feature (PNG/JPEG bytes in the parquet) -> (T, H, W, 3) uint8."""
    from PIL import Image

    return np.stack([np.asarray(Image.open(io.BytesIO(cell["bytes"])).convert("RGB")) for cell in cells])


def _existing_imports(out: Path, source_root: Path) -> dict[Path, int]:
    """The readable episodes already in `out` and the source episode each holds (an interrupted import resumes
    and skips them). `out` may hold only episodes imported from the same dataset: anything else is refused."""
    found: dict[Path, int] = {}
    if not out.is_dir():
        return found
    root = str(source_root.resolve())
    for path in list_episodes(out):
        try:
            attrs = read_episode(path, load_images=False).attrs
        except EpisodeFileError:
            continue  # a broken file is rewritten
        if attrs.get("lerobot_root") != root:
            raise ValueError(
                f"{out} already holds episodes not imported from {source_root}; choose another --out or remove them"
            )
        if "lerobot_episode" in attrs:
            found[path] = int(attrs["lerobot_episode"])
    return found

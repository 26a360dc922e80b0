"""Rerun recordings of episodes: dataset demonstrations (`maeact view`) and policy rollouts (the evaluator).

One ``.rrd`` file holds ONE recording with any number of episodes, each under its own entity prefix
``episode_<k>/`` (k = 0, 1, ... in the order they were logged), so a whole evaluation or dataset opens as one
file and episodes can be compared side by side. Two timelines: ``step`` (sequence, control step) and
``sim_time`` (seconds, ``step * CONTROL_DT``); every episode starts at step 0.

Entity paths (``<joint>`` is one of `JOINT_NAMES`, ``<task>`` a task name):

============================================  ===============================================================
``episode_<k>/camera/<cam>``                   camera frame (JPEG `rr.EncodedImage`, or raw `rr.Image`)
``episode_<k>/qpos/<joint>``                   measured joint position, `rr.Scalars`
``episode_<k>/action/<joint>``                 commanded joint target, `rr.Scalars`
``episode_<k>/action_chunk/<joint>``           rollouts: the chunk predicted at this step, `rr.BarChart` of the
                                               next C targets (x = steps ahead, 0 = this step)
``episode_<k>/task_probs/<task>``              rollouts: the prototype's task probability psi, `rr.Scalars`
``episode_<k>/reward``                         rollouts: reward stage, `rr.Scalars`
``episode_<k>/success``                        rollouts: 1 once the task is solved, else 0, `rr.Scalars`
``episode_<k>/meta``                           static: task, seed, success, ... (`rr.AnyValues` + markdown)
============================================  ===============================================================

The file is written atomically (temp file + rename on `close`), so a crashed evaluation never leaves a
truncated recording behind, and a default blueprint (cameras in a row, a qpos-vs-action plot per joint, task
probabilities and reward) is sent on `close`, built from what was actually logged.

Reading back: rerun 0.41 has no ``rerun.dataframe`` module any more, and its DataFusion reader
(``ChunkStore.reader``) needs the optional ``datafusion`` package; `Recording` reads through the chunk API
(``rerun.chunk.RrdReader``), which needs only pyarrow.
"""

from __future__ import annotations

import io
import logging
import uuid
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from PIL import Image as PILImage

from maeact.data.atomic import atomic_path
from maeact.data.hdf5 import Episode, list_episodes, read_episode
from maeact.envs.robot import ACTION_DIM, CONTROL_DT

log = logging.getLogger(__name__)

APPLICATION_ID = "maeact"
"""Rerun application id: the viewer keeps one blueprint per application id."""

DEFAULT_JPEG_QUALITY = 90
"""JPEG quality of logged frames (None: raw RGB). Measured on a 480x640 sim frame: 11 KB a step in the .rrd at
quality 90 vs 30 KB raw (rerun LZ4-compresses raw frames; a viewer holds them decoded, 922 KB each)."""

_ARM_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate", "gripper")
JOINT_NAMES: tuple[str, ...] = tuple(f"{side}_{joint}" for side in ("left", "right") for joint in _ARM_JOINTS)
"""Names of the 14 qpos / action entries, in the policy-facing order of `maeact.envs.robot`."""
assert len(JOINT_NAMES) == ACTION_DIM

_QPOS_COLOR = (31, 119, 180)
_ACTION_COLOR = (255, 127, 14)
_PALETTE = ((44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127))


def episode_prefix(index: int) -> str:
    """Entity prefix of the `index`-th episode of a recording."""
    return f"episode_{index}"


@dataclass
class _Layout:
    """What one episode logged, so the blueprint shows exactly that."""

    index: int
    meta: dict[str, Any] = field(default_factory=dict)
    cameras: list[str] = field(default_factory=list)
    tasks: list[str] = field(default_factory=list)
    has_chunk: bool = False
    has_reward: bool = False
    has_success: bool = False

    @property
    def prefix(self) -> str:
        return episode_prefix(self.index)


class EpisodeRecorder:
    """Log episodes into one ``.rrd`` recording; the file appears (atomically) on `close`.

    Uses its own `rr.RecordingStream` (never the global one), so several recorders can coexist. Use it as a
    context manager: a clean exit saves the file, an exception discards it.

    Args:
        out: the ``.rrd`` file to write.
        application_id: rerun application id (the viewer remembers one layout per id).
        recording_name: shown in the viewer's recording list (default: the file name).
        jpeg_quality: JPEG quality of camera frames, or None for raw RGB (lossless, ~3x larger on disk).

    Examples:
        >>> import tempfile, numpy as np
        >>> out = Path(tempfile.mkdtemp()) / "rollouts.rrd"
        >>> with EpisodeRecorder(out) as rec:
        ...     k = rec.begin_episode(task="transfer_cube", seed=0)
        ...     for t in range(3):
        ...         rec.log_step(t, qpos=np.zeros(14), action=np.zeros(14), task_probs={"transfer_cube": 0.9})
        ...     rec.end_episode(success=False)
        >>> Recording(out).scalars("episode_0/task_probs/transfer_cube")[0].tolist()
        [0, 1, 2]
    """

    def __init__(
        self,
        out: str | Path,
        *,
        application_id: str = APPLICATION_ID,
        recording_name: str | None = None,
        jpeg_quality: int | None = DEFAULT_JPEG_QUALITY,
    ):
        self.out = Path(out)
        self.jpeg_quality = jpeg_quality
        self._episodes: list[_Layout] = []
        self._current: _Layout | None = None
        self._closed = False
        self._atomic = atomic_path(self.out)
        tmp = self._atomic.__enter__()
        try:
            self.stream = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
            self.stream.set_log_time_enabled(False)  # wall-clock time is noise next to step / sim_time
            self.stream.save(tmp)
            self.stream.send_recording_name(recording_name or self.out.stem)
        except BaseException as e:
            self._atomic.__exit__(type(e), e, e.__traceback__)
            raise

    # -- rollouts: one step at a time ---------------------------------------------------------------------------
    def begin_episode(self, **meta: Any) -> int:
        """Start a new episode (ending the open one); `meta` (task, seed, ...) is stored with it. Returns k."""
        if self._current is not None:
            self.end_episode()
        self._check_open()
        self._current = _Layout(len(self._episodes), meta=dict(meta))
        self._episodes.append(self._current)
        self._log_joint_styles(self._current)
        return self._current.index

    def log_step(
        self,
        step: int,
        *,
        qpos: Any,
        action: Any | None = None,
        images: Mapping[str, Any] | None = None,
        action_chunk: Any | None = None,
        task_probs: Mapping[str, float] | None = None,
        reward: float | None = None,
        success: bool | None = None,
    ) -> None:
        """Log one control step of the open episode (arrays: numpy or CPU tensors, raw joint units).

        Args:
            qpos: (14,) measured joints. action: (14,) commanded targets.
            images: camera -> (H, W, 3) or (3, H, W) uint8 frame.
            action_chunk: (C, 14) predicted targets for steps ``step .. step + C - 1``.
            task_probs: task name -> probability (the prototype's psi).
            reward: reward stage. success: whether the task is solved at this step.
        """
        ep = self._require_episode()
        # Check everything before logging anything, so a bad call leaves no half-logged step behind.
        frames = {cam: _hwc(frame) for cam, frame in (images or {}).items()}
        joints = {"qpos": _joints(qpos, "qpos")}
        if action is not None:
            joints["action"] = _joints(action, "action")
        chunk = _chunk(action_chunk) if action_chunk is not None else None
        s = self.stream
        s.set_time("step", sequence=int(step))
        s.set_time("sim_time", duration=int(step) * CONTROL_DT)
        for cam, frame in frames.items():
            _remember(ep.cameras, cam)
            s.log(f"{ep.prefix}/camera/{cam}", self._image(frame), strict=True)
        for group, values in joints.items():
            for name, v in zip(JOINT_NAMES, values, strict=True):
                s.log(f"{ep.prefix}/{group}/{name}", rr.Scalars(float(v)), strict=True)
        if chunk is not None:
            ep.has_chunk = True
            for name, future in zip(JOINT_NAMES, chunk.T, strict=True):
                s.log(f"{ep.prefix}/action_chunk/{name}", rr.BarChart(future, color=_ACTION_COLOR), strict=True)
        for task, p in (task_probs or {}).items():
            self._log_task_style(ep, task)
            s.log(f"{ep.prefix}/task_probs/{task}", rr.Scalars(float(p)), strict=True)
        if reward is not None:
            ep.has_reward = True
            s.log(f"{ep.prefix}/reward", rr.Scalars(float(reward)), strict=True)
        if success is not None:
            ep.has_success = True
            s.log(f"{ep.prefix}/success", rr.Scalars(float(bool(success))), strict=True)

    def end_episode(self, **meta: Any) -> None:
        """Close the open episode; `meta` (e.g. ``success=True``) is merged into what `begin_episode` got."""
        ep = self._require_episode()
        ep.meta.update(meta)
        self._log_meta(ep)
        self._current = None

    # -- datasets: a whole episode at once ----------------------------------------------------------------------
    def log_episode(
        self,
        episode: Episode,
        *,
        cameras: Sequence[str] | None = None,
        task_probs: Mapping[str, Any] | None = None,
        reward: Any | None = None,
        **meta: Any,
    ) -> int:
        """Log a complete episode column-wise (`rr.send_columns`: one call per entity, fast). Returns k.

        Args:
            episode: a demonstration (`maeact.data.hdf5.read_episode`) or a finished rollout.
            cameras: cameras to log (default: all the episode holds).
            task_probs: task name -> (T,) probabilities. reward: (T,) reward stages.
            meta: merged over ``episode.attrs`` into the episode's metadata.
        """
        k = self.begin_episode(**{**episode.attrs, **meta})
        ep = self._require_episode()
        n = len(episode)
        steps = np.arange(n)
        index = [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("sim_time", duration=steps * CONTROL_DT)]
        for cam in cameras if cameras is not None else list(episode.images):
            if cam not in episode.images:
                raise ValueError(f"episode has no camera {cam!r} (it has {sorted(episode.images)}); pick one of those")
            _remember(ep.cameras, cam)
            self._send_frames(f"{ep.prefix}/camera/{cam}", index, episode.images[cam])
        for group, values in (("qpos", episode.qpos), ("action", episode.action)):
            for j, name in enumerate(JOINT_NAMES):
                self._send_scalars(f"{ep.prefix}/{group}/{name}", index, values[:, j])
        for task, probs in (task_probs or {}).items():
            self._log_task_style(ep, task)
            self._send_scalars(f"{ep.prefix}/task_probs/{task}", index, _series(probs, n, f"task_probs[{task!r}]"))
        if reward is not None:
            ep.has_reward = True
            self._send_scalars(f"{ep.prefix}/reward", index, _series(reward, n, "reward"))
        self.end_episode()
        return k

    # -- closing ------------------------------------------------------------------------------------------------
    def close(self) -> Path:
        """Send the blueprint, finish the file and move it onto `out`. Idempotent; returns `out`."""
        if self._closed:
            return self.out
        try:
            if self._current is not None:
                self.end_episode()
            self.stream.send_blueprint(default_blueprint(self._episodes), make_active=True, make_default=True)
        except BaseException as e:
            self.abort(e)
            raise
        self._finish_stream()
        self._atomic.__exit__(None, None, None)
        log.info("wrote %s (%d episodes, %.1f MB)", self.out, len(self._episodes), self.out.stat().st_size / 1e6)
        return self.out

    def abort(self, exc: BaseException | None = None) -> None:
        """Stop recording and delete the temporary file; `out` is left as it was."""
        if self._closed:
            return
        self._finish_stream()
        exc = exc or _Aborted(f"recording {self.out} aborted")
        self._atomic.__exit__(type(exc), exc, exc.__traceback__)

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc is None:
            self.close()
        else:
            self.abort(exc)

    # -- internals ----------------------------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"recorder for {self.out} is closed; create a new EpisodeRecorder")

    def _require_episode(self) -> _Layout:
        self._check_open()
        if self._current is None:
            raise RuntimeError("no open episode: call begin_episode() before log_step()/end_episode()")
        return self._current

    def _finish_stream(self) -> None:
        """Flush and close the file sink, so the footer is written before the rename."""
        self._closed = True
        self.stream.flush()
        self.stream.disconnect()

    def _image(self, frame: np.ndarray) -> rr.Image | rr.EncodedImage:
        if self.jpeg_quality is None:
            return rr.Image(frame, color_model="RGB")
        return rr.EncodedImage(contents=_jpeg(frame, self.jpeg_quality), media_type="image/jpeg")

    def _send_frames(self, entity: str, index: list[rr.TimeColumn], frames: np.ndarray) -> None:
        if self.jpeg_quality is None:
            n, h, w, _ = frames.shape
            fmt = rr.components.ImageFormat(width=w, height=h, color_model="RGB", channel_datatype="U8")
            self.stream.log(entity, rr.Image.from_fields(format=fmt), static=True, strict=True)
            columns = rr.Image.columns(buffer=frames.reshape(n, -1))
        else:
            blobs = [_jpeg(f, self.jpeg_quality) for f in frames]
            columns = rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(blobs))
        self.stream.send_columns(entity, indexes=index, columns=columns, strict=True)

    def _send_scalars(self, entity: str, index: list[rr.TimeColumn], values: np.ndarray) -> None:
        columns = rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64))
        self.stream.send_columns(entity, indexes=index, columns=columns, strict=True)

    def _log_joint_styles(self, ep: _Layout) -> None:
        for name in JOINT_NAMES:
            for group, color in (("qpos", _QPOS_COLOR), ("action", _ACTION_COLOR)):
                style = rr.SeriesLines(names=group, colors=color)
                self.stream.log(f"{ep.prefix}/{group}/{name}", style, static=True, strict=True)

    def _log_task_style(self, ep: _Layout, task: str) -> None:
        if task in ep.tasks:
            return
        ep.tasks.append(task)
        style = rr.SeriesLines(names=task, colors=_PALETTE[(len(ep.tasks) - 1) % len(_PALETTE)])
        self.stream.log(f"{ep.prefix}/task_probs/{task}", style, static=True, strict=True)

    def _log_meta(self, ep: _Layout) -> None:
        meta = {k: _plain(v) for k, v in ep.meta.items()}
        rows = "\n".join(f"| {k} | {v} |" for k, v in meta.items())
        text = f"## {ep.prefix}\n\n| key | value |\n| --- | --- |\n{rows}\n"
        parts: list[Any] = [rr.TextDocument(text, media_type="text/markdown")]
        if meta:
            parts.append(rr.AnyValues(**meta))
        self.stream.log(f"{ep.prefix}/meta", *parts, static=True, strict=True)


class _Aborted(Exception):
    """Raised into the atomic write to make it discard the temporary file."""


# -- blueprint ------------------------------------------------------------------------------------------------
def default_blueprint(episodes: Sequence[_Layout]) -> rrb.Blueprint:
    """One tab per episode: cameras in a row, qpos vs action per joint (a 2 x 7 grid), task probs and reward."""
    tabs = [_episode_view(ep) for ep in episodes]
    return rrb.Blueprint(rrb.Tabs(*tabs), rrb.TimePanel(state="expanded"), auto_views=False)


def _episode_view(ep: _Layout) -> rrb.Container:
    root = f"/{ep.prefix}"
    rows: list[rrb.Container | rrb.View] = []
    shares: list[float] = []
    if ep.cameras:
        rows.append(rrb.Horizontal(*[rrb.Spatial2DView(name=c, origin=f"{root}/camera/{c}") for c in ep.cameras]))
        shares.append(2.0)
    joints: rrb.Container = rrb.Grid(
        *[
            rrb.TimeSeriesView(name=j, origin=root, contents=[f"$origin/qpos/{j}", f"$origin/action/{j}"])
            for j in JOINT_NAMES
        ],
        grid_columns=len(_ARM_JOINTS),
        name="qpos vs action",
    )
    if ep.has_chunk:
        chunks = rrb.Grid(
            *[rrb.BarChartView(name=j, origin=f"{root}/action_chunk/{j}") for j in JOINT_NAMES],
            grid_columns=len(_ARM_JOINTS),
            name="predicted chunk",
        )
        joints = rrb.Tabs(joints, chunks)
    rows.append(joints)
    shares.append(3.0)
    bottom: list[rrb.View] = []
    if ep.tasks:
        probs_axis = rrb.ScalarAxis(range=(0.0, 1.0))
        bottom.append(rrb.TimeSeriesView(name="task probabilities", origin=f"{root}/task_probs", axis_y=probs_axis))
    if ep.has_reward or ep.has_success:
        contents = [p for p, has in (("$origin/reward", ep.has_reward), ("$origin/success", ep.has_success)) if has]
        bottom.append(rrb.TimeSeriesView(name="reward", origin=root, contents=contents))
    bottom.append(rrb.TextDocumentView(name="episode", origin=f"{root}/meta"))
    rows.append(rrb.Horizontal(*bottom))
    shares.append(1.5)
    return rrb.Vertical(*rows, row_shares=shares, name=ep.prefix.replace("_", " "))


# -- conversions ----------------------------------------------------------------------------------------------
def _joints(values: Any, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float32).reshape(-1)
    if arr.shape != (ACTION_DIM,):
        raise ValueError(f"{what} must have {ACTION_DIM} values (both arms), got shape {np.shape(values)}")
    return arr


def _chunk(values: Any) -> np.ndarray:
    chunk = np.asarray(values, dtype=np.float32)
    if chunk.ndim != 2 or chunk.shape[1] != ACTION_DIM:
        raise ValueError(f"action_chunk must have shape (C, {ACTION_DIM}), got {chunk.shape}")
    return chunk


def _series(values: Any, n: int, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if len(arr) != n:
        raise ValueError(f"{what} has {len(arr)} values but the episode has {n} steps")
    return arr


def _hwc(frame: Any) -> np.ndarray:
    """Accept the env's (3, H, W) frames as well as HDF5's (H, W, 3)."""
    arr = np.asarray(frame)
    if arr.ndim == 3 and arr.shape[0] == 3 and arr.shape[-1] != 3:
        arr = np.moveaxis(arr, 0, -1)
    if arr.ndim != 3 or arr.shape[-1] != 3 or arr.dtype != np.uint8:
        raise ValueError(f"camera frame must be (H, W, 3) or (3, H, W) uint8, got {arr.shape} {arr.dtype}")
    return np.ascontiguousarray(arr)


def _jpeg(frame: np.ndarray, quality: int) -> bytes:
    buf = io.BytesIO()
    PILImage.fromarray(frame).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def _plain(value: Any) -> str | int | float | bool:
    """HDF5 attrs -> the scalar types AnyValues stores (bytes from the reference files become text)."""
    if isinstance(value, bytes):
        return value.decode(errors="replace")
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, str | int | float | bool):
        return value
    return str(value)


def _remember(items: list[str], item: str) -> None:
    if item not in items:
        items.append(item)


# -- datasets -> .rrd (`maeact view`) -------------------------------------------------------------------------
def record_dataset_episode(
    path_or_episode: str | Path | Episode,
    out_rrd: str | Path,
    *,
    cameras: Sequence[str] | None = None,
    jpeg_quality: int | None = DEFAULT_JPEG_QUALITY,
) -> Path:
    """Write one demonstration (an ``episode_<i>.hdf5`` file or an `Episode`) to `out_rrd` as ``episode_0``."""
    if isinstance(path_or_episode, Episode):
        episode, source = path_or_episode, {}
    else:
        episode, source = read_episode(path_or_episode, cameras=cameras), {"source": Path(path_or_episode).name}
    with EpisodeRecorder(out_rrd, jpeg_quality=jpeg_quality) as rec:
        rec.log_episode(episode, cameras=cameras, **source)
    return Path(out_rrd)


def run_view(target: Path, out: Path | None, episodes: int | None, cameras: list[str] | None) -> Path:
    """`maeact view`: episodes of a dataset folder (or one ``.hdf5`` file) -> one ``.rrd``; returns its path.

    The default output sits next to the data: ``<folder>/episodes.rrd`` or ``<file>.rrd``.
    """
    target = Path(target)
    files = _episode_files(target)
    if episodes is not None:
        if episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {episodes}")
        files = files[:episodes]
    out = Path(out) if out is not None else (target / "episodes.rrd" if target.is_dir() else target.with_suffix(".rrd"))
    with EpisodeRecorder(out, recording_name=target.name) as rec:
        for path in files:
            rec.log_episode(read_episode(path, cameras=cameras), cameras=cameras, source=path.name)
    log.info("open it with: rerun %s", out)
    return out


def _episode_files(target: Path) -> list[Path]:
    if not target.exists():
        raise FileNotFoundError(
            f"{target} does not exist; pass a dataset folder of episode_<i>.hdf5 files or one such file"
        )
    if target.is_dir():
        files = list_episodes(target)
        if not files:
            raise ValueError(f"{target} holds no episode_<i>.hdf5 files; collect some with `maeact collect`")
        return files
    if target.suffix != ".hdf5":
        raise ValueError(f"{target} is not an episode file (expected .hdf5); pass an episode_<i>.hdf5 or its folder")
    return [target]


# -- reading back ---------------------------------------------------------------------------------------------
class Recording:
    """A saved ``.rrd`` read back through rerun's chunk API (chunks load lazily, only for the entity asked for).

    Examples:
        >>> import tempfile
        >>> out = Path(tempfile.mkdtemp()) / "r.rrd"
        >>> with EpisodeRecorder(out) as rec:
        ...     _ = rec.begin_episode(task="insertion")
        ...     rec.log_step(0, qpos=np.arange(14), reward=1)
        >>> rec = Recording(out)
        >>> rec.scalars("episode_0/qpos/left_shoulder")[1].tolist(), rec.metadata(0)["task"]
        ([1.0], 'insertion')
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"recording {self.path} does not exist; write one with `maeact view` or eval")
        self._reader = rr.chunk.RrdReader(self.path)
        self._store = self._reader.store()

    def entities(self) -> dict[str, int]:
        """Entity path (no leading slash) -> number of rows on the ``step`` timeline (reads every chunk)."""
        rows: dict[str, int] = {}
        for chunk in self._store.stream().filter(has_timeline="step"):
            path = chunk.entity_path.lstrip("/")
            rows[path] = rows.get(path, 0) + chunk.num_rows
        return rows

    def episodes(self) -> list[int]:
        """Episode indices k present (``episode_<k>/...``)."""
        found = {int(p.split("/")[0].removeprefix("episode_")) for p in self.entities() if p.startswith("episode_")}
        return sorted(found)

    def column(self, entity: str, component: str) -> tuple[np.ndarray, list]:
        """(steps, values) of one component (e.g. ``"Scalars:scalars"``) of one entity, ordered by step."""
        steps: list[int] = []
        values: list = []
        for batch in self._batches(entity, has_timeline="step"):
            if component not in batch.schema.names:
                continue
            steps.extend(batch.column("step").to_pylist())
            values.extend(batch.column(component).to_pylist())
        order = np.argsort(np.asarray(steps, dtype=np.int64), kind="stable")
        return np.asarray(steps, dtype=np.int64)[order], [values[i] for i in order]

    def scalars(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        """(steps, values) of a `rr.Scalars` entity such as ``episode_0/qpos/left_waist``."""
        steps, values = self.column(entity, "Scalars:scalars")
        return steps, np.asarray([v[0] for v in values], dtype=np.float64)

    def task_probs(self, episode: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(steps, task name -> probabilities) of one episode; empty when none were logged."""
        prefix = f"{episode_prefix(episode)}/task_probs/"
        names = sorted(p.removeprefix(prefix) for p in self.entities() if p.startswith(prefix))
        series = {name: self.scalars(prefix + name) for name in names}
        steps = next(iter(series.values()))[0] if series else np.zeros(0, dtype=np.int64)
        return steps, {name: values for name, (_, values) in series.items()}

    def action_chunk(self, episode: int, step: int) -> np.ndarray:
        """The (C, 14) chunk predicted at `step` (rows: steps ``step .. step + C - 1``)."""
        cols = []
        for name in JOINT_NAMES:
            steps, charts = self.column(f"{episode_prefix(episode)}/action_chunk/{name}", "BarChart:values")
            hits = [c for s, c in zip(steps, charts, strict=True) if s == step]
            if not hits:
                raise KeyError(f"{self.path}: no action chunk at step {step} of episode {episode}")
            cols.append(hits[-1][0]["buffer"])
        return np.asarray(cols, dtype=np.float32).T

    def metadata(self, episode: int = 0) -> dict[str, Any]:
        """The static metadata of one episode (task, seed, success, ...)."""
        meta: dict[str, Any] = {}
        for batch in self._batches(f"{episode_prefix(episode)}/meta", is_static=True):
            for name in batch.schema.names:
                if not name.startswith(("rerun.", "TextDocument:")):
                    meta[name] = batch.column(name).to_pylist()[-1][0]
        return meta

    def blueprint_names(self) -> list[str]:
        """Display names of the views and containers in the recording's blueprint."""
        names: list[str] = []
        for store in self._reader.blueprints():
            for chunk in rr.chunk.RrdReader(self.path).stream(store=store):
                batch = chunk.to_record_batch()
                for col in batch.schema.names:
                    if col.endswith(":display_name"):
                        names.extend(v[0] for v in batch.column(col).to_pylist() if v)
        return names

    def _batches(self, entity: str, **where: Any) -> Iterator[pa.RecordBatch]:
        for chunk in self._store.stream().filter(content=f"/{entity.lstrip('/')}", **where):
            yield chunk.to_record_batch()

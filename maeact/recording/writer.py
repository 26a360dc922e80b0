"""Writing Rerun recordings of episodes: dataset demonstrations (`maeact view`) and policy rollouts.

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

Reading back is `maeact.recording.reader.Recording`; `maeact view` is `maeact.recording.view`.
"""

from __future__ import annotations

import io
import logging
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import rerun as rr
from PIL import Image as PILImage

from maeact.data.atomic import atomic_path
from maeact.data.hdf5 import Episode
from maeact.envs.robot import ACTION_DIM, CONTROL_DT
from maeact.recording.blueprint import JOINT_NAMES, EpisodeLayout, default_blueprint

log = logging.getLogger(__name__)

APPLICATION_ID = "maeact"
"""Rerun application id: the viewer keeps one blueprint per application id."""

DEFAULT_JPEG_QUALITY = 90
"""JPEG quality of logged frames (None: raw RGB). Measured on a 480x640 sim frame: 11 KB a step in the .rrd at
quality 90 vs 30 KB raw (rerun LZ4-compresses raw frames; a viewer holds them decoded, 922 KB each)."""

_QPOS_COLOR = (31, 119, 180)
_ACTION_COLOR = (255, 127, 14)
_PALETTE = ((44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127))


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
        >>> from maeact.recording import Recording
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
        self._episodes: list[EpisodeLayout] = []
        self._current: EpisodeLayout | None = None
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
        self._current = EpisodeLayout(len(self._episodes), meta=dict(meta))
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
        success: Any | None = None,
        action_chunks: Sequence[Any | None] | None = None,
        **meta: Any,
    ) -> int:
        """Log a complete episode column-wise (`rr.send_columns`: one call per entity, fast). Returns k.

        Args:
            episode: a demonstration (`maeact.data.hdf5.read_episode`) or a finished rollout.
            cameras: cameras to log (default: all the episode holds).
            task_probs: task name -> (T,) probabilities. reward: (T,) reward stages. success: (T,) 0/1.
            action_chunks: per step, the (C, 14) chunk predicted there or None (bar charts are logged per step:
                rerun 0.41's ``BarChart.columns`` takes one tensor per call).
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
        if success is not None:
            ep.has_success = True
            self._send_scalars(f"{ep.prefix}/success", index, _series(success, n, "success"))
        for t, chunk in enumerate(action_chunks or []):
            if chunk is None:
                continue
            ep.has_chunk = True
            self.stream.set_time("step", sequence=t)
            self.stream.set_time("sim_time", duration=t * CONTROL_DT)
            for name, future in zip(JOINT_NAMES, _chunk(chunk).T, strict=True):
                self.stream.log(
                    f"{ep.prefix}/action_chunk/{name}", rr.BarChart(future, color=_ACTION_COLOR), strict=True
                )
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

    def _require_episode(self) -> EpisodeLayout:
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

    def _log_joint_styles(self, ep: EpisodeLayout) -> None:
        for name in JOINT_NAMES:
            for group, color in (("qpos", _QPOS_COLOR), ("action", _ACTION_COLOR)):
                style = rr.SeriesLines(names=group, colors=color)
                self.stream.log(f"{ep.prefix}/{group}/{name}", style, static=True, strict=True)

    def _log_task_style(self, ep: EpisodeLayout, task: str) -> None:
        if task in ep.tasks:
            return
        ep.tasks.append(task)
        style = rr.SeriesLines(names=task, colors=_PALETTE[(len(ep.tasks) - 1) % len(_PALETTE)])
        self.stream.log(f"{ep.prefix}/task_probs/{task}", style, static=True, strict=True)

    def _log_meta(self, ep: EpisodeLayout) -> None:
        meta = {k: _plain(v) for k, v in ep.meta.items()}
        rows = "\n".join(f"| {k} | {v} |" for k, v in meta.items())
        text = f"## {ep.prefix}\n\n| key | value |\n| --- | --- |\n{rows}\n"
        parts: list[Any] = [rr.TextDocument(text, media_type="text/markdown")]
        if meta:
            parts.append(rr.AnyValues(**meta))
        self.stream.log(f"{ep.prefix}/meta", *parts, static=True, strict=True)


class _Aborted(Exception):
    """Raised into the atomic write to make it discard the temporary file."""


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

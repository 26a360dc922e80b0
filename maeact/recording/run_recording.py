"""A training run's Rerun recording, ``<run>/rollouts.rrd``: what its selection rollouts did and its curves.

At every selection point the first episode per task (the recorded episodes of `maeact.evaluation.evaluate`)
goes in under ``selection/step_<n>/<task>/``, and the scalars the run logs (losses, validation, selection
success) under ``metrics/`` on the ``train_step`` timeline (`maeact.recording.run_layout`). The file is grown a
segment per selection point (`maeact.recording.segments`: always complete, so a killed run leaves a readable
file); with ``serve_port`` the same stream also goes to a gRPC server that viewers connect to while it trains.
A resumed run continues the same recording (its recording id is read from the file).
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from maeact.envs.robot import CONTROL_DT, JOINT_NAMES
from maeact.recording.run_layout import TRAIN_STEP, RunLayout, selection_prefix
from maeact.recording.segments import append_segment, recording_id
from maeact.recording.writer import DEFAULT_JPEG_QUALITY, _jpeg, _plain

log = logging.getLogger(__name__)

RUN_RECORDING = "rollouts.rrd"
"""The recording's file name in a run folder."""
APPLICATION_ID = "maeact_training"
"""Its rerun application id (the viewer keeps one layout per id, apart from the evaluations' ``maeact``)."""
_EARLY, _LATE = np.array((158, 202, 225)), np.array((8, 48, 107))  # light -> dark blue over training


class RunRecording:
    """Selection episodes and scalars of one run into ``<run>/rollouts.rrd`` (and a gRPC server with
    ``serve_port``). Each method only reads what it is given: the rollouts it records are already played."""

    def __init__(self, run: str | Path, total_steps: int, *, serve_port: int | None = None,
                 jpeg_quality: int | None = DEFAULT_JPEG_QUALITY) -> None:  # fmt: skip
        self.path = Path(run) / RUN_RECORDING
        self.total_steps = max(int(total_steps), 1)
        self.jpeg_quality = jpeg_quality
        self.layout = RunLayout.read(self.path) if self.path.is_file() else RunLayout()
        self.recording_id = recording_id(self.path) or str(uuid.uuid4())
        self.stream = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id)
        self.stream.set_log_time_enabled(False)  # wall-clock time is noise beside train_step / step
        self._segment = self.stream.binary_stream()
        self.url: str | None = None
        if serve_port is not None:
            server = rr.GrpcServerSink(port=serve_port)
            self.stream.set_sinks(server, self._segment)
            self.url = server.uri
            log.info("rerun: serving the run's recording at %s (open it with `rerun %s`)", self.url, self.url)
        self.stream.send_recording_name(Path(run).name)
        self._closed = False

    def log_scalars(self, metrics: Mapping[str, float], step: int) -> None:
        """Scalars at training step ``step`` (sent with the next segment, and at once to a server's viewers)."""
        self.stream.set_time(TRAIN_STEP, sequence=int(step))
        for name, value in metrics.items():
            self.layout.add(metric=name)
            self.stream.log(f"metrics/{name}", rr.Scalars(float(value)), strict=True)
        self.stream.reset_time()

    def log_selection(self, step: int, results: Sequence[Any], task_names: Sequence[str]) -> None:
        """The recorded episodes (`EpisodeResult` with ``frames``) of the selection rollout at ``step``, then the
        blueprint and a new segment of the file."""
        for result in results:
            self._log_episode(int(step), result, list(task_names))
        self.write_segment()

    def write_segment(self) -> None:
        """Merge what was logged since the last segment into the file, with the blueprint of all it now holds
        (sent to a server's viewers too)."""
        blueprint = self.layout.blueprint()
        if self.url is not None:
            self.stream.send_blueprint(blueprint, make_active=True, make_default=True)
        append_segment(self.path, self._segment.read(flush=True), blueprint, application_id=APPLICATION_ID,
                       recording=self.recording_id)  # fmt: skip

    def close(self) -> None:
        """Write the last segment and stop the stream (and its server). Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.write_segment()
        finally:
            self.stream.disconnect()

    # -- internals ----------------------------------------------------------------------------------------------
    def _log_episode(self, step: int, result: Any, task_names: list[str]) -> None:
        f = result.frames
        prefix = selection_prefix(step, result.task)
        n = len(f["qpos"])
        t = np.arange(n)
        index = [rr.TimeColumn("step", sequence=t), rr.TimeColumn("sim_time", duration=t * CONTROL_DT),
                 rr.TimeColumn(TRAIN_STEP, sequence=np.full(n, step))]  # fmt: skip
        self.layout.add(step=step, task=result.task)
        color = tuple(int(c) for c in _EARLY + (_LATE - _EARLY) * min(step / self.total_steps, 1.0))
        s = self.stream
        for group, values in (("qpos", f["qpos"]), ("action", f["action"])):
            table = np.stack(values).astype(np.float64)
            for j, name in enumerate(JOINT_NAMES):
                s.log(f"{prefix}/{group}/{name}", rr.SeriesLines(names=f"{group} @ {step}", colors=color), static=True)
                s.send_columns(f"{prefix}/{group}/{name}", indexes=index,
                               columns=rr.Scalars.columns(scalars=table[:, j]))  # fmt: skip
        for name, values in (("reward", f["reward"]), ("success", np.asarray(f["success"], dtype=np.float64))):
            s.log(f"{prefix}/{name}", rr.SeriesLines(names=f"{name} @ {step}", colors=color), static=True)
            s.send_columns(f"{prefix}/{name}", indexes=index, columns=rr.Scalars.columns(scalars=np.asarray(values)))
        probs = f["probs"]
        if probs and probs[0] is not None:
            table = np.stack([p if p is not None else np.full(len(task_names), np.nan) for p in probs])
            for i, task in enumerate(task_names):
                s.send_columns(f"{prefix}/task_probs/{task}", indexes=index,
                               columns=rr.Scalars.columns(scalars=table[:, i].astype(np.float64)))  # fmt: skip
        for cam in f["images"][0] if f["images"] else ():
            self.layout.add(camera=cam)
            frames = [frame[cam] for frame in f["images"]]
            if self.jpeg_quality is None:
                columns = rr.Image.columns(buffer=np.stack(frames).reshape(n, -1))
                h, w, _ = frames[0].shape
                fmt = rr.components.ImageFormat(width=w, height=h, color_model="RGB", channel_datatype="U8")
                s.log(f"{prefix}/camera/{cam}", rr.Image.from_fields(format=fmt), static=True)
            else:
                blobs = [_jpeg(np.ascontiguousarray(frame), self.jpeg_quality) for frame in frames]
                columns = rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * n)
            s.send_columns(f"{prefix}/camera/{cam}", indexes=index, columns=columns)
        meta = {"task": result.task, "seed": result.seed + result.episode, "train_step": step,
                "success": bool(result.success), "max_reward": result.max_reward,
                "episode_return": result.episode_return}  # fmt: skip
        rows = "\n".join(f"| {k} | {_plain(v)} |" for k, v in meta.items())
        text = rr.TextDocument(f"## {prefix}\n\n| key | value |\n| --- | --- |\n{rows}\n", media_type="text/markdown")
        s.log(f"{prefix}/meta", text, rr.AnyValues(**meta), static=True)

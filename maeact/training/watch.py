"""Watching a run while it trains: its selection rollouts and curves in a Rerun recording (``train.rerun``), and
with ``logger=wandb`` one rollout video per selection point in the wandb run.

Both are loggers of the run (`maeact.training.loggers`): every scalar the run logs reaches them as it does the
CSV files, and the selection rollouts hand them the episodes they recorded (:func:`record_selection`). Watching
never stops a run: a recording that fails is a warning, and the training goes on.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from torchrl.record.loggers import Logger

if TYPE_CHECKING:  # rerun (~0.35 s to import) loads only when a run records
    from maeact.recording.run_recording import RunRecording

log = logging.getLogger(__name__)

VIDEO_KEY = "eval/rollout_video"
"""The wandb key of the selection rollouts' video (on ``eval/step``, beside ``eval/success_<task>``)."""


class RerunLogger(Logger):
    """A torchrl logger whose experiment is the run's `RunRecording`: scalars go onto its ``train_step`` timeline."""

    def __init__(self, recording: RunRecording) -> None:
        self.recording = recording
        super().__init__(exp_name="rerun", log_dir=str(recording.path.parent))

    def _create_experiment(self) -> RunRecording:
        return self.recording

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        self.recording.log_scalars({name: value}, step or 0)

    def log_video(self, name: str, video: Any, step: int | None = None, **kwargs: Any) -> None:
        return None  # episodes come whole, through record_selection

    def log_hparams(self, cfg: Any) -> None:
        return None

    def log_histogram(self, name: str, data: Sequence, **kwargs: Any) -> None:
        return None

    def __repr__(self) -> str:
        return f"RerunLogger({self.recording.path})"


def rerun_logger(out: Path, total_steps: int, mode: str, port: int) -> RerunLogger:
    """The run's Rerun logger for ``train.rerun`` = ``file`` or ``serve`` (a taken port is a one-line error)."""
    serve = port if mode == "serve" else None
    if serve is not None:
        with socket.socket() as probe:  # rerun only logs a failed bind, and would serve nothing
            try:
                probe.bind(("0.0.0.0", serve))
            except OSError as e:
                raise ValueError(
                    f"train.rerun=serve: port {serve} is taken ({e.strerror}); serve on another with "
                    "train.rerun_port=<port>, or record to the file only with train.rerun=file"
                ) from None
    from maeact.recording.run_recording import RunRecording

    return RerunLogger(RunRecording(out, total_steps, serve_port=serve))


def wants_episodes(loggers: Sequence[Logger]) -> bool:
    """Whether a logger of the run takes the selection rollouts' recorded episodes."""
    from torchrl.record.loggers.wandb import WandbLogger

    return any(isinstance(logger, RerunLogger | WandbLogger) for logger in loggers)


def record_selection(
    loggers: Sequence[Logger], step: int, results: Sequence[Any], task_names: Sequence[str], folder: Path
) -> None:
    """Hand the selection rollout's recorded episodes (one per task, with frames) at ``step`` to the loggers
    (``folder``: the rollout's own, ``eval/step_<n>``, where the wandb video's file stays)."""
    from torchrl.record.loggers.wandb import WandbLogger

    for logger in loggers:
        try:
            if isinstance(logger, RerunLogger):
                logger.recording.log_selection(step, results, task_names)
            elif isinstance(logger, WandbLogger):
                log_rollout_video(logger, step, results, folder)
        except Exception as e:  # watching never stops the run
            log.warning("step %d: recording the selection rollout for %r failed (%s: %s); training goes on",
                        step, logger, type(e).__name__, e)  # fmt: skip


def log_rollout_video(logger: Any, step: int, results: Sequence[Any], folder: Path, every: int = 2) -> bool:
    """One video of the recorded episodes side by side (their first camera, every ``every``-th frame) at
    ``eval/step`` = ``step``, kept as ``folder/rollouts.gif``; False when they hold no frames (a state-only
    policy's selection episodes)."""
    import wandb

    from maeact.recording.video import tile, write_gif

    clips = []
    for r in results:
        images = r.frames["images"] if r.frames else []
        if images and images[0]:
            cam = next(iter(images[0]))
            clips.append(np.stack([frame[cam] for frame in images[::every]]))
    if not clips:
        return False
    path = write_gif(tile(clips), Path(folder) / "rollouts.gif", fps=50 / every)
    logger.experiment.define_metric(VIDEO_KEY, step_metric="eval/step")
    logger.experiment.log({VIDEO_KEY: wandb.Video(str(path), format="gif"), "eval/step": step})
    return True

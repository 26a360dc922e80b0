"""Rerun recordings: the writer (+ its default blueprint), the reader, and the `maeact view` command."""

from maeact.recording.blueprint import JOINT_NAMES, default_blueprint, episode_prefix
from maeact.recording.reader import Recording
from maeact.recording.view import record_dataset_episode, run_view
from maeact.recording.writer import DEFAULT_JPEG_QUALITY, EpisodeRecorder

__all__ = [
    "DEFAULT_JPEG_QUALITY",
    "JOINT_NAMES",
    "EpisodeRecorder",
    "Recording",
    "default_blueprint",
    "episode_prefix",
    "record_dataset_episode",
    "run_view",
]

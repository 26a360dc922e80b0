"""LeRobot datasets in and out: the on-disk LeRobotDataset format v3.0 (what LeRobot 0.4 records and loads).

A LeRobotDataset folder holds ``meta/info.json`` (fps, features, path templates), ``meta/tasks.parquet`` (task
strings), ``meta/episodes/chunk-*/file-*.parquet`` (one row per episode: length, frame range, which data and
video file holds it and where), ``meta/stats.json``, frames in ``data/chunk-*/file-*.parquet`` and one mp4 per
camera and file in ``videos/<key>/chunk-*/file-*.mp4`` (several episodes may share one file, each at its own
time range). Read and written with pyarrow and PyAV (the ``lerobot`` extra: ``pip install -e ".[lerobot]"``),
not the ``lerobot`` package itself, which pins another torch.

Modules: `layout` (the format's constants and metadata reader), `export` (our episodes -> a LeRobotDataset),
`importer` (a LeRobotDataset -> our episodes).
"""

from maeact.data.lerobot.export import export_lerobot
from maeact.data.lerobot.importer import FeatureKeys, import_lerobot
from maeact.data.lerobot.layout import LeRobotFormatError, LeRobotSource, open_lerobot

__all__ = ["FeatureKeys", "LeRobotFormatError", "LeRobotSource", "export_lerobot", "import_lerobot", "open_lerobot"]

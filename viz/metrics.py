"""Reading a run's CSV curves (``step,value`` rows, as TorchRL's CSVLogger writes them): one reader for every
figure script and ``scripts/selection_curve.py``."""

from __future__ import annotations

import csv
from pathlib import Path


def read_curve(path: Path) -> list[tuple[int, float]]:
    """The (step, value) points of one CSV; none for a missing file (a metric the run never logged)."""
    if not path.is_file():
        return []
    with open(path) as f:
        return [(int(float(step)), float(value)) for step, value in csv.reader(f)]


def scalars(run: Path) -> Path:
    """The run's CSV metrics folder (a run folder's ``metrics/scalars`` or a results copy's ``metrics``)."""
    return run / "metrics" / "scalars" if (run / "metrics" / "scalars").is_dir() else run / "metrics"

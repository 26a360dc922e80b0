"""viz/task_probs.py: a PNG of the right size from a tiny recording, from arrays, and clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image as PILImage

from maeact.recording import EpisodeRecorder
from viz import task_probs as viz


@pytest.fixture
def recording(tmp_path) -> Path:
    out = tmp_path / "rollouts.rrd"
    with EpisodeRecorder(out) as rec:
        rec.begin_episode(task="insertion", seed=0)
        for t in range(15):
            p = min(1.0, 0.5 + t / 20)
            rec.log_step(t, qpos=np.zeros(14), task_probs={"transfer_cube": 1 - p, "insertion": p})
        rec.end_episode(success=True)
        rec.begin_episode(task="transfer_cube")  # no task probabilities (a scripted baseline, say)
        rec.log_step(0, qpos=np.zeros(14))
    return out


def _png_size(path: Path) -> tuple[int, int]:
    with PILImage.open(path) as im:
        assert im.format == "PNG"
        return im.size


def test_from_recording(recording):
    out = viz.main([str(recording)])
    assert out == recording.with_name("rollouts_task_probs_ep0.png")
    assert out.stat().st_size > 1000 and _png_size(out) == (640, 320)


def test_from_arrays(tmp_path):
    steps = np.arange(10)
    out = viz.plot_task_probs(
        steps, {"a": steps / 10, "b": 1 - steps / 10}, tmp_path / "p" / "x.png", size_px=(400, 200)
    )
    assert _png_size(out) == (400, 200)
    # a plot of different data is a different image (the lines are really drawn)
    other = viz.plot_task_probs(steps, {"a": 1 - steps / 10, "b": steps / 10}, tmp_path / "y.png", size_px=(400, 200))
    assert out.read_bytes() != other.read_bytes()


def test_errors(recording, tmp_path):
    with pytest.raises(ValueError, match=r"episode 1 has no task probabilities \(episodes in the file: \[0, 1\]\)"):
        viz.plot_recording(recording, episode=1)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        viz.plot_recording(tmp_path / "missing.rrd")
    with pytest.raises(ValueError, match="no task probabilities to plot"):
        viz.plot_task_probs(np.arange(3), {}, tmp_path / "z.png")

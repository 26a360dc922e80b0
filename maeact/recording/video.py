"""A rollout's frames as an animated GIF: what a wandb run shows as a video (Pillow only; wandb's own encoding
from arrays needs moviepy, which the project does not install)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from maeact.data.atomic import write_atomic


def tile(clips: Sequence[np.ndarray]) -> np.ndarray:
    """Clips (T_i, H_i, W_i, 3) side by side, as one (T, H, sum W, 3) clip: the shorter ones hold their last frame,
    the lower ones are padded with black at the bottom."""
    if not clips:
        raise ValueError("tile needs at least one clip")
    t = max(len(c) for c in clips)
    h = max(c.shape[1] for c in clips)
    padded = []
    for c in clips:
        c = np.concatenate([c, np.repeat(c[-1:], t - len(c), axis=0)]) if len(c) < t else c
        padded.append(np.pad(c, ((0, 0), (0, h - c.shape[1]), (0, 0), (0, 0))))
    return np.concatenate(padded, axis=2)


def write_gif(frames: np.ndarray, path: str | Path, fps: float = 25.0) -> Path:
    """(T, H, W, 3) uint8 frames -> an animated GIF at ``path`` (atomically)."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
        raise ValueError(f"frames must be (T, H, W, 3) uint8 with T >= 1, got {frames.shape} {frames.dtype}")
    images = [Image.fromarray(f) for f in frames]
    duration = max(round(1000 / fps), 20)  # ms a frame (browsers play faster GIFs slowly)
    write_atomic(path, lambda p: images[0].save(p, format="GIF", save_all=True, append_images=images[1:],
                                                duration=duration, loop=0))  # fmt: skip
    return Path(path)

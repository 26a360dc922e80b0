"""How a scene's offscreen camera renders: the settings a dataset is collected with and its evaluation reuses.

A policy sees images as its training data was rendered, so the render settings travel with the data (meta.json)
into the policy's processor and from there into every evaluation env. Light on purpose (no MuJoCo import): the
processor reads these at deployment.
"""

from __future__ import annotations

from typing import NamedTuple

DEFAULT_MULTISAMPLE = 4
"""Samples per pixel of the offscreen render: MuJoCo's default ``vis.quality.offsamples``, which every scene keeps
and every dataset collected before the setting existed was rendered with."""


class RenderSettings(NamedTuple):
    """How a task's training data was rendered, so an evaluation renders the policy's inputs the same way."""

    image_size: tuple[int, int]
    shadows: bool
    multisample: int
    """Samples per pixel (0: none). A 120x160 frame renders ~2x faster without (results/bench/render.txt), but
    edges change, so it is a dataset's setting like shadows, not an evaluation switch."""

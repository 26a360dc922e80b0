"""LeRobot's feature statistics (``meta/stats.json`` and the per-episode ``stats/...`` columns): min, max,
mean, std, count and the quantiles its quantile normalisation reads; images per channel in [0, 1]."""

from __future__ import annotations

import numpy as np

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
"""The quantiles LeRobot's statistics carry (``q01`` ... ``q99``)."""


def feature_stats(values: np.ndarray, axes: int | tuple[int, ...] = 0, keepdims: bool = False) -> dict[str, list]:
    """LeRobot's statistics of one feature: min, max, mean, std, count and the quantiles."""
    values = values.astype(np.float64)
    out = {
        "min": values.min(axis=axes, keepdims=keepdims),
        "max": values.max(axis=axes, keepdims=keepdims),
        "mean": values.mean(axis=axes, keepdims=keepdims),
        "std": values.std(axis=axes, keepdims=keepdims),
    }
    for q in QUANTILES:
        out[f"q{round(q * 100):02d}"] = np.quantile(values, q, axis=axes, keepdims=keepdims)
    if keepdims:  # images: per channel, shaped (3, 1, 1) as LeRobot keeps them
        out = {k: np.squeeze(v, axis=0) for k, v in out.items()}
    result = {k: v.tolist() for k, v in out.items()}
    result["count"] = [int(values.shape[0])]
    return result


def image_stats(frames: np.ndarray, max_frames: int = 100) -> dict[str, list]:
    """Per-channel statistics of a camera in [0, 1] over evenly spaced frames (LeRobot samples too)."""
    idx = np.linspace(0, len(frames) - 1, min(len(frames), max_frames)).round().astype(int)
    sample = frames[idx].transpose(0, 3, 1, 2) / 255.0  # (N, 3, H, W)
    stats = feature_stats(sample, axes=(0, 2, 3), keepdims=True)
    stats["count"] = [len(idx)]
    return stats


def aggregate(per_episode: list[dict[str, list]]) -> dict[str, list]:
    """Dataset statistics from per-episode ones (count-weighted mean and variance, extreme min/max; quantiles
    as count-weighted means, which is how LeRobot aggregates them too)."""
    counts = np.array([s["count"][0] for s in per_episode], dtype=np.float64)
    weights = counts / counts.sum()

    def stack(key):
        return np.stack([np.asarray(s[key], dtype=np.float64) for s in per_episode])

    w = weights.reshape(-1, *([1] * (stack("mean").ndim - 1)))
    mean = (stack("mean") * w).sum(axis=0)
    var = ((stack("std") ** 2 + (stack("mean") - mean) ** 2) * w).sum(axis=0)
    out = {"min": stack("min").min(axis=0), "max": stack("max").max(axis=0), "mean": mean, "std": np.sqrt(var)}
    for key in per_episode[0]:
        if key.startswith("q"):
            out[key] = (stack(key) * w).sum(axis=0)
    result = {k: v.tolist() for k, v in out.items()}
    result["count"] = [int(counts.sum())]
    return result

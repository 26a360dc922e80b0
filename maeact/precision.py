"""``train.amp: auto`` and ``train.channels_last: auto``: bf16 autocast and channels-last where the hardware
and the policy gain.

bf16 autocast pays where matrix units run bf16 natively: CUDA devices with bf16 support and CPUs with AMX-BF16
or AVX512-BF16. It is chosen automatically for IMAGE policies only: the ResNet backbone dominates their step
and gains most (a training step 2.5x faster than fp32 at the reference shape and 1.6x at 120x160 with
channels-last on this project's 2-core Sapphire Rapids, `bench/compare.py`), while the state-only policies'
matrices are small (D 128-256, ~20 tokens): the D 128 state-only mini's step is 105 ms in fp32 and 108 ms under bf16
(`bench/floor.py`), and every state-only result of this project (the CPU studies) was measured in fp32, so
``auto`` keeps them there while those studies run. A multi-task state-only row gains 1.6x a step in bf16 and
learns the same (`results/precision-state`): a new study sets ``train.amp=true``.
channels-last memory format serves the convolutions: in training ``auto`` turns it on for image policies on CUDA
and, on a CPU, together with bf16 autocast (oneDNN's fast convolutions there). In fp32 on a CPU it does not pay:
the study's 60x80 image rows on a 2-core AVX2 EPYC, 1 thread, a second training on the other core, ran a
one-task step in 1.01-1.20 s contiguous vs 1.39-1.52 s channels-last, and a two-task step level within the noise
(2.13 vs 2.30 s over 10 steps; results/bench/train_images_channels_last.txt), so fp32 CPU training stays
contiguous. An explicit true/false always wins. `resolve_training_precision` writes the decision into the recipe before
the run folder's config.yaml is written, so the record says what ran.

Evaluation queries at batch 1, where small images make bf16 a loss on a CPU (:func:`resolve_inference_precision`,
`bench/inference.py`, 1 thread, ms per query, fp32 / fp32 + channels-last / bf16 / bf16 + channels-last):
60x80 mini 14.7 / 12.7 / 22.6 / 19.8; 120x160 at D 256 29.0 / 26.1 / 30.5 / 27.5; the reference 480x640
335.7 / 311.3 / 215.4 / 154.5. So ``auto`` at inference is channels-last for image policies, plus bf16 on CUDA
and, on a native-bf16 CPU, for images of at least :data:`BF16_CPU_MIN_PIXELS`.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

import torch
from tensordict import TensorDictBase

from maeact.config import RecipeConfig

log = logging.getLogger(__name__)

BF16_CPU_FLAGS = ("amx_bf16", "avx512_bf16")
"""/proc/cpuinfo flags of native bf16 matrix instructions (oneDNN only emulates bf16 without them)."""


@functools.cache
def cpu_has_native_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """Whether this CPU multiplies bf16 matrices natively (Linux flags; elsewhere: no)."""
    try:
        flags = next((line for line in cpuinfo.read_text().splitlines() if line.startswith("flags")), "").split()
    except OSError:
        return False
    return any(flag in flags for flag in BF16_CPU_FLAGS)


def has_fast_bf16(device: torch.device) -> bool:
    """Native bf16 on `device`: CUDA with bf16 support, or a CPU with AMX-BF16 / AVX512-BF16."""
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    if device.type == "cpu":
        return cpu_has_native_bf16()
    return False


def resolve_amp(setting: bool | str, observation: str, device: torch.device) -> bool:
    """bf16 autocast on or off: `setting` when it is a bool; ``auto`` = an image policy on native-bf16 hardware."""
    if isinstance(setting, bool):
        return setting
    return observation == "images" and has_fast_bf16(device)


def warn_if_emulated_bf16(amp: bool, device: torch.device, key: str = "train.amp") -> None:
    """Say so when bf16 autocast was asked for on a CPU that only emulates it: the run is correct but several
    times slower (a state-only MAE-ACT row: 10.5 s a step in bf16 vs 2.0 s in fp32 on a 2-core AVX2 EPYC)."""
    if amp and device.type == "cpu" and not has_fast_bf16(device):
        log.warning(
            "%s=true on a CPU without native bf16 (no %s flag in /proc/cpuinfo): oneDNN emulates it, several "
            "times slower than fp32; %s=auto picks fp32 here",
            key, " / ".join(BF16_CPU_FLAGS), key,
        )  # fmt: skip


def resolve_channels_last(setting: bool | str, observation: str) -> bool:
    """channels-last for batch-1 rollouts: `setting` when it is a bool; ``auto`` = on for image policies."""
    if isinstance(setting, bool):
        return setting
    return observation == "images"


def resolve_training_channels_last(setting: bool | str, observation: str, device: torch.device, amp: bool) -> bool:
    """channels-last in training: `setting` when it is a bool; ``auto`` = an image policy on CUDA, or on a CPU
    under bf16 autocast (where it was measured to pay; fp32 CPU convolutions ran slower channels-last)."""
    if isinstance(setting, bool):
        return setting
    return observation == "images" and (device.type == "cuda" or amp)


def resolve_training_precision(recipe: RecipeConfig, device: torch.device) -> RecipeConfig:
    """Replace ``auto`` in ``recipe.train.amp`` / ``channels_last`` by what it means on `device` (in place)."""
    cfg, observation = recipe.train, recipe.model.observation
    amp = resolve_amp(cfg.amp, observation, device)
    channels_last = resolve_training_channels_last(cfg.channels_last, observation, device, amp)
    if "auto" in (cfg.amp, cfg.channels_last):
        log.info("precision (%s policy on %s): amp=%s, channels_last=%s", observation, device.type, amp, channels_last)
    warn_if_emulated_bf16(amp, device)
    cfg.amp, cfg.channels_last = amp, channels_last
    return recipe


BF16_CPU_MIN_PIXELS = 240 * 320
"""Smallest policy input (H x W) for which batch-1 bf16 is chosen on a CPU: measured a loss at 120x160 and a
2x gain at 480x640; the crossover in between is not measured, this is its geometric middle."""


def resolve_inference_precision(
    amp: bool | str,
    channels_last: bool | str,
    observation: str,
    device: torch.device,
    image_size: tuple[int, int] | None = None,
) -> tuple[bool, bool]:
    """``(amp, channels_last)`` of batch-1 rollouts; explicit bools win. ``image_size``: the policy's input H x W
    (None: the full 480x640 frame)."""
    if isinstance(amp, str):
        h, w = image_size or (480, 640)
        amp = (
            observation == "images"
            and has_fast_bf16(device)
            and (device.type == "cuda" or h * w >= BF16_CPU_MIN_PIXELS)
        )
    warn_if_emulated_bf16(amp, device, key="amp")
    return amp, resolve_channels_last(channels_last, observation)


def images_channels_last(td: TensorDictBase) -> TensorDictBase:
    """Lay every camera's images out channels-last, in place (the memory format of a converted backbone)."""
    if ("observation", "images") in td.keys(include_nested=True):
        images = td["observation", "images"]
        for cam in list(images.keys()):
            images[cam] = images[cam].contiguous(memory_format=torch.channels_last)
    return td

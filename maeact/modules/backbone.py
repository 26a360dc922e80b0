"""Observation tokens: a frozen-BN ResNet18 feature map per camera (ACT's backbone), or one object-state token.

The ResNet is the only part trained with the separate backbone learning rate, so it is a module of its own;
the 1x1 projection to D and the 2-D sine positions (DETR's, ``normalize=True``) form the next module.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from pathlib import Path
from typing import ClassVar

import torch
from torch import Tensor, nn

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
RESNET18_CHANNELS = 512
_BODY = ("conv1", "bn1", "relu", "maxpool", "layer1", "layer2", "layer3", "layer4")


class BackboneWeightsNotFoundError(FileNotFoundError):
    """``model.backbone.weights`` names a file that does not exist."""


class BackboneWeightsError(ValueError):
    """``model.backbone.weights`` is not a torchvision resnet18 ``state_dict``."""


def resnet18_body(weights: str | None = None) -> nn.Sequential:
    """torchvision resnet18 up to ``layer4`` (no avgpool / fc), batch-norm frozen (stats and affine are buffers).

    ``weights`` is an optional local ``.pth`` with a torchvision resnet18 ``state_dict``; its ``fc`` entries are
    accepted and dropped. Nothing is downloaded.
    """
    from torchvision.models import resnet18  # ~0.35 s to import: only image policies need it
    from torchvision.ops.misc import FrozenBatchNorm2d

    net = resnet18(weights=None, norm_layer=FrozenBatchNorm2d)
    if weights is not None:
        _load_weights(net, Path(weights))
    return nn.Sequential(OrderedDict((name, getattr(net, name)) for name in _BODY))


def _load_weights(net: nn.Module, path: Path) -> None:
    fix = "point model.backbone.weights at torch.save(torchvision.models.resnet18(...).state_dict()) or null"
    if not path.is_file():
        raise BackboneWeightsNotFoundError(f"backbone weights file {path} not found; {fix}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise BackboneWeightsError(f"backbone weights file {path} could not be read ({err}); {fix}") from err
    if not isinstance(state, dict) or not all(isinstance(v, Tensor) for v in state.values()):
        raise BackboneWeightsError(f"backbone weights file {path} is not a flat state_dict of tensors; {fix}")
    try:
        missing, unexpected = net.load_state_dict(state, strict=False)
    except RuntimeError as err:
        first = str(err).strip().splitlines()[-1].strip()
        raise BackboneWeightsError(f"backbone weights file {path} has wrong shapes ({first}); {fix}") from err
    if missing or unexpected:
        raise BackboneWeightsError(
            f"backbone weights file {path} does not match resnet18: {len(missing)} missing keys "
            f"{missing[:3]}, {len(unexpected)} unexpected keys {unexpected[:3]}; {fix}"
        )


class ImageBackbone(nn.Module):
    """ResNet18 feature maps of every camera, computed in one batched pass through a shared backbone.

    Reads ``("observation", "images", <cam>)`` [B, 3, H, W] uint8 for each camera (scaled to [0, 1] and
    normalised with the ImageNet mean/std here). Writes ``("backbone", "features")`` [B, ncam, 512, H/32, W/32].
    """

    component: ClassVar[str] = "backbone"

    def __init__(self, weights: str | None = None) -> None:
        super().__init__()
        self.body = resnet18_body(weights)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, *images: Tensor) -> Tensor:
        shapes = {tuple(image.shape) for image in images}
        if len(shapes) != 1:
            raise ValueError(f"all cameras must share one image shape [B, 3, H, W], got {sorted(shapes)}")
        batch = images[0].shape[0]
        x = torch.cat(images, dim=0).to(self.mean.dtype).div_(255.0)
        x = (x - self.mean) / self.std
        features = self.body(x)  # [ncam * B, 512, h, w], camera-major
        return features.unflatten(0, (len(images), batch)).transpose(0, 1)


def sine_positions_2d(
    height: int, width: int, dim: int, temperature: float = 10000.0, device: torch.device | None = None
) -> Tensor:
    """DETR's 2-D sine positions with ``normalize=True``: [height * width, dim], y features then x features.

    Each axis gets dim / 2 features, pairs (sin, cos) of the coordinate normalised to (0, 2*pi] and divided by
    temperature ** (2k / (dim / 2)). Computed on ``device`` directly (a few tiny kernels, no host copy).
    """
    per_axis = dim // 2
    freqs = temperature ** (torch.arange(0, per_axis, 2, dtype=torch.float32, device=device) / per_axis)

    def encode(n: int) -> Tensor:
        coords = torch.arange(1, n + 1, dtype=torch.float32, device=device) / (n + 1e-6) * (2 * math.pi)
        angles = coords[:, None] / freqs
        return torch.stack((angles.sin(), angles.cos()), dim=-1).flatten(1)  # [n, per_axis]

    y, x = encode(height), encode(width)
    return torch.cat((y[:, None].expand(-1, width, -1), x[None].expand(height, -1, -1)), dim=-1).flatten(0, 1)


class ImageTokens(nn.Module):
    """Project feature maps to D (1x1 conv, ACT's ``input_proj``) and flatten every camera into tokens.

    Reads ``("backbone", "features")`` [B, ncam, 512, h, w]. Writes ``("tokens", "obs")`` [B, ncam*h*w, D] and
    ``("tokens", "obs_pos")`` [B, ncam*h*w, D]: each camera gets the same sine positions (as ACT, which
    concatenates per-camera maps along the width).
    """

    component: ClassVar[str] = "other"

    def __init__(self, hidden_dim: int, in_channels: int = RESNET18_CHANNELS) -> None:
        super().__init__()
        self.hidden_dim = hidden_dim
        self.input_proj = nn.Conv2d(in_channels, hidden_dim, kernel_size=1)

    def forward(self, features: Tensor) -> tuple[Tensor, Tensor]:
        batch, ncam, _, height, width = features.shape
        x = self.input_proj(features.flatten(0, 1))  # [B * ncam, D, h, w]
        tokens = x.flatten(2).transpose(1, 2).reshape(batch, ncam * height * width, self.hidden_dim)
        pos = sine_positions_2d(height, width, self.hidden_dim, device=x.device).to(x.dtype)
        pos = pos.repeat(ncam, 1).expand(batch, -1, -1)
        return tokens, pos


class StateTokens(nn.Module):
    """State-only variant: the object state becomes one token with a learned position.

    Reads ``("observation", "env_state")`` [B, S]. Writes ``("tokens", "obs")`` [B, 1, D] and
    ``("tokens", "obs_pos")`` [B, 1, D].
    """

    component: ClassVar[str] = "other"

    def __init__(self, env_state_dim: int, hidden_dim: int) -> None:
        super().__init__()
        self.env_state_proj = nn.Linear(env_state_dim, hidden_dim)
        self.pos_embed = nn.Embedding(1, hidden_dim)

    def forward(self, env_state: Tensor) -> tuple[Tensor, Tensor]:
        tokens = self.env_state_proj(env_state).unsqueeze(1)
        return tokens, self.pos_embed.weight.unsqueeze(0).expand(tokens.shape[0], -1, -1)

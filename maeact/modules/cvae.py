"""CVAE posterior q_phi(z | a_{t:t+c}, j_t) (Eq. 2) and the projection of z into the encoder's latent token.

z is sampled here whenever an action chunk is present (training and validation). TorchRL runs loss forwards
under DETERMINISTIC exploration, so sampling is deliberately not gated on the exploration type. Without an
action chunk (inference) z = 0, as in ACT (Eq. 3).
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import Tensor, nn

from maeact.modules.transformer import EncoderStack


def sinusoid_table(length: int, dim: int) -> Tensor:
    """Fixed 1-D sinusoidal positions [length, dim]: sin on even, cos on odd features (Vaswani et al.)."""
    position = torch.arange(length, dtype=torch.float64)[:, None]
    exponent = 2 * (torch.arange(dim) // 2) / dim
    angles = position / torch.pow(10000.0, exponent)[None]
    table = torch.where(torch.arange(dim) % 2 == 0, angles.sin(), angles.cos())
    return table.float()


class PosteriorEncoder(nn.Module):
    """Transformer over [CLS, qpos, a_1..a_C]; CLS -> Linear(D, 2 * latent) -> (mu, logvar); z reparametrised.

    Padded actions are masked out of attention (CLS and qpos never are), so they cannot change mu or logvar.
    Reads ``("observation", "qpos")`` [B, 14], ``"action"`` [B, C, 14] (optional), ``"action_is_pad"`` [B, C]
    (optional). Writes ``("latent", "mu")``, ``("latent", "logvar")``, ``("latent", "z")`` [B, latent]; all three
    are zeros when ``"action"`` is absent.
    """

    component: ClassVar[str] = "cvae encoder"

    def __init__(
        self,
        qpos_dim: int,
        action_dim: int,
        chunk_size: int,
        latent_dim: int,
        dim: int,
        num_layers: int,
        nheads: int,
        ff_dim: int,
        dropout: float,
    ) -> None:
        super().__init__()
        self.latent_dim = latent_dim
        self.cls_embed = nn.Embedding(1, dim)
        self.encoder_joint_proj = nn.Linear(qpos_dim, dim)
        self.encoder_action_proj = nn.Linear(action_dim, dim)
        self.encoder = EncoderStack(num_layers, dim, nheads, ff_dim, dropout)
        self.latent_proj = nn.Linear(dim, 2 * latent_dim)
        self.register_buffer("pos_table", sinusoid_table(chunk_size + 2, dim), persistent=False)

    def forward(
        self, qpos: Tensor, action: Tensor | None = None, is_pad: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        batch = qpos.shape[0]
        if action is None:
            zeros = qpos.new_zeros(batch, self.latent_dim)
            return zeros, zeros, zeros
        if action.ndim != 3 or action.shape[1] + 2 > self.pos_table.shape[0]:
            raise ValueError(
                f"'action' must be a chunk [B, C<={self.pos_table.shape[0] - 2}, A], got {tuple(action.shape)}; "
                "at inference leave 'action' out of the policy input (the executors do)"
            )
        chunk = action.shape[1]
        tokens = torch.cat(
            (
                self.cls_embed.weight.expand(batch, 1, -1),
                self.encoder_joint_proj(qpos).unsqueeze(1),
                self.encoder_action_proj(action),
            ),
            dim=1,
        )
        pos = self.pos_table[: chunk + 2].to(tokens.dtype).expand(batch, -1, -1)
        pad_mask = None
        if is_pad is not None:
            pad_mask = torch.cat((is_pad.new_zeros(batch, 2), is_pad), dim=1).bool()
        cls = self.encoder(tokens, pos, pad_mask)[:, 0]
        mu, logvar = self.latent_proj(cls).split(self.latent_dim, dim=-1)
        z = mu + (0.5 * logvar).exp() * torch.randn_like(mu)
        return mu, logvar, z


class LatentProjection(nn.Module):
    """ACT's ``latent_out_proj``: z -> the encoder's latent token.

    Reads ``("latent", "z")`` [B, latent]. Writes ``("latent", "token")`` [B, D].
    """

    component: ClassVar[str] = "other"

    def __init__(self, latent_dim: int, dim: int) -> None:
        super().__init__()
        self.latent_out_proj = nn.Linear(latent_dim, dim)

    def forward(self, z: Tensor) -> Tensor:
        return self.latent_out_proj(z)

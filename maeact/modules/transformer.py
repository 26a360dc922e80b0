"""DETR-style post-norm transformer: f_enc and f_dec of Eq. 9.

Positions are added to queries and keys at every layer (never to values), as DETR and ACT do. The decoder starts
from zero targets; its query positions are ACT's learned query embedding or the action expert embeddings
(Eq. 10-13), written under ``"queries"`` by :mod:`maeact.modules.embeddings`.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import Tensor, nn


class EncoderLayer(nn.Module):
    """Post-norm self-attention + feed-forward block; ``pos`` is added to queries and keys."""

    def __init__(self, dim: int, nheads: int, ff_dim: int, dropout: float) -> None:
        super().__init__()
        self.self_attn = nn.MultiheadAttention(dim, nheads, dropout=dropout, batch_first=True)
        self.linear1 = nn.Linear(dim, ff_dim)
        self.linear2 = nn.Linear(ff_dim, dim)
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: Tensor, pos: Tensor, pad_mask: Tensor | None = None) -> Tensor:
        qk = x + pos
        attended = self.self_attn(qk, qk, x, key_padding_mask=pad_mask, need_weights=False)[0]
        x = self.norm1(x + self.dropout(attended))
        return self.norm2(x + self.dropout(self.linear2(self.dropout(self.linear1(x).relu()))))


class EncoderStack(nn.Module):
    """``num_layers`` encoder layers, no final norm (post-norm, as DETR/ACT); shared by the CVAE encoder."""

    def __init__(self, num_layers: int, dim: int, nheads: int, ff_dim: int, dropout: float) -> None:
        super().__init__()
        self.layers = nn.ModuleList(EncoderLayer(dim, nheads, ff_dim, dropout) for _ in range(num_layers))

    def forward(self, x: Tensor, pos: Tensor, pad_mask: Tensor | None = None) -> Tensor:
        for layer in self.layers:
            x = layer(x, pos, pad_mask)
        return x


class DecoderLayer(nn.Module):
    """Post-norm self-attention, cross-attention to the encoder memory, feed-forward."""

    def __init__(self, dim: int, nheads: int, ff_dim: int, dropout: float) -> None:
        super().__init__()
        self.self_attn = nn.MultiheadAttention(dim, nheads, dropout=dropout, batch_first=True)
        self.cross_attn = nn.MultiheadAttention(dim, nheads, dropout=dropout, batch_first=True)
        self.linear1 = nn.Linear(dim, ff_dim)
        self.linear2 = nn.Linear(ff_dim, dim)
        self.norm1 = nn.LayerNorm(dim)
        self.norm2 = nn.LayerNorm(dim)
        self.norm3 = nn.LayerNorm(dim)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: Tensor, query_pos: Tensor, memory: Tensor, memory_pos: Tensor) -> Tensor:
        qk = x + query_pos
        x = self.norm1(x + self.dropout(self.self_attn(qk, qk, x, need_weights=False)[0]))
        attended = self.cross_attn(x + query_pos, memory + memory_pos, memory, need_weights=False)[0]
        x = self.norm2(x + self.dropout(attended))
        return self.norm3(x + self.dropout(self.linear2(self.dropout(self.linear1(x).relu()))))


class EncoderInputs(nn.Module):
    """Assemble the encoder sequence [latent token, qpos token, observation tokens] and its positions.

    The two 1-D tokens get ACT's learned ``additional_pos_embed``; observation tokens bring their own positions.
    Reads ``("latent", "token")`` [B, D], ``("observation", "qpos")`` [B, 14], ``("tokens", "obs")`` [B, T_o, D],
    ``("tokens", "obs_pos")`` [B, T_o, D]. Writes ``("encoder", "tokens")`` and ``("encoder", "pos")``
    [B, 2 + T_o, D].
    """

    component: ClassVar[str] = "other"

    def __init__(self, qpos_dim: int, dim: int) -> None:
        super().__init__()
        self.qpos_proj = nn.Linear(qpos_dim, dim)
        self.additional_pos_embed = nn.Embedding(2, dim)

    def forward(self, latent: Tensor, qpos: Tensor, obs: Tensor, obs_pos: Tensor) -> tuple[Tensor, Tensor]:
        batch = obs.shape[0]
        tokens = torch.cat((latent.unsqueeze(1), self.qpos_proj(qpos).unsqueeze(1), obs), dim=1)
        pos = torch.cat((self.additional_pos_embed.weight.expand(batch, -1, -1), obs_pos), dim=1)
        return tokens, pos


class TransformerEncoder(nn.Module):
    """f_enc (Eq. 9): encodes observation and style variable z into the memory the decoder and psi read.

    Reads ``("encoder", "tokens")``, ``("encoder", "pos")`` [B, T, D]. Writes ``("encoder", "memory")`` [B, T, D].
    """

    component: ClassVar[str] = "transformer encoder"

    def __init__(self, num_layers: int, dim: int, nheads: int, ff_dim: int, dropout: float) -> None:
        super().__init__()
        self.encoder = EncoderStack(num_layers, dim, nheads, ff_dim, dropout)

    def forward(self, tokens: Tensor, pos: Tensor) -> Tensor:
        return self.encoder(tokens, pos)


class TransformerDecoder(nn.Module):
    """f_dec without its action head (f'_dec of Eq. 14): zero targets, ``queries`` as query positions.

    Returns the normalised output of the LAST layer. (The reference built 7 layers and used the first layer's
    output; ``decoder_layers: 1`` is that model, 7 only reproduces its size.)
    Reads ``("encoder", "memory")``, ``("encoder", "pos")`` [B, T, D] and ``"queries"`` [B, C, D].
    Writes ``("decoder", "hidden")`` [B, C, D].
    """

    component: ClassVar[str] = "transformer decoder"

    def __init__(self, num_layers: int, dim: int, nheads: int, ff_dim: int, dropout: float) -> None:
        super().__init__()
        self.layers = nn.ModuleList(DecoderLayer(dim, nheads, ff_dim, dropout) for _ in range(num_layers))
        self.norm = nn.LayerNorm(dim)

    def forward(self, memory: Tensor, memory_pos: Tensor, queries: Tensor) -> Tensor:
        x = queries.new_zeros(queries.shape)
        for layer in self.layers:
            x = layer(x, queries, memory, memory_pos)
        return self.norm(x)

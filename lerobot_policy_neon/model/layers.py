"""Small building blocks of the "Parameter Golf v2" decoder."""

from __future__ import annotations

import torch
from torch import Tensor, nn


def relu2(x: Tensor) -> Tensor:
    return torch.relu(x).square()


def softcap(x: Tensor, cap: float) -> Tensor:
    """c * tanh(x / c): identity near 0, bounded by ±c; cap = 0 disables it."""
    return cap * torch.tanh(x / cap) if cap > 0 else x


class GolfMLP(nn.Module):
    """Pre-norm ReLU² MLP residual block with a learned residual scale: x + a * MLP(RMSNorm(x))."""

    def __init__(self, dim: int, ratio: int, dropout: float = 0.0):
        super().__init__()
        self.norm = nn.RMSNorm(dim)
        self.up = nn.Linear(dim, dim * ratio)
        self.down = nn.Linear(dim * ratio, dim)
        self.drop = nn.Dropout(dropout)
        self.scale = nn.Parameter(torch.ones(dim))

    def forward(self, x: Tensor) -> Tensor:
        return x + self.scale * self.drop(self.down(relu2(self.up(self.norm(x)))))


class CrossAttention(nn.Module):
    """Pre-norm cross-attention residual block with a learned residual scale."""

    def __init__(self, dim: int, heads: int, dropout: float = 0.0):
        super().__init__()
        self.norm_q = nn.RMSNorm(dim)
        self.attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.scale = nn.Parameter(torch.ones(dim))

    def forward(self, q: Tensor, memory: Tensor, memory_mask: Tensor) -> Tensor:
        out, _ = self.attn(self.norm_q(q), memory, memory, key_padding_mask=~memory_mask, need_weights=False)
        return q + self.scale * out


class MLPEncoder(nn.Module):
    """A vector modality (proprioception, EEF state) -> one token."""

    def __init__(self, in_dim: int, dim: int):
        super().__init__()
        self.inp = nn.Linear(in_dim, dim)
        self.out = nn.Linear(dim, dim)
        self.norm = nn.RMSNorm(dim)

    def forward(self, x: Tensor) -> Tensor:
        return self.norm(self.out(relu2(self.inp(x))))

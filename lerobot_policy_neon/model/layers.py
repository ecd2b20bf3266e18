"""Small building blocks of the "Parameter Golf v2" decoder."""

from __future__ import annotations

import torch
import torch.nn.functional as F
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
    """Pre-norm cross-attention residual block with a learned residual scale.

    The weights live in an `nn.MultiheadAttention` (its state-dict layout); the attention itself is
    computed here so that the memory's keys and values can also arrive computed ahead
    (`keys_values`, model/streamed_keys.py)."""

    def __init__(self, dim: int, heads: int, dropout: float = 0.0):
        super().__init__()
        self.norm_q = nn.RMSNorm(dim)
        self.attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.scale = nn.Parameter(torch.ones(dim))

    def keys_values(self, memory: Tensor) -> tuple[Tensor, Tensor]:
        """memory (B, N, d) -> its keys and values (B, N, d) each."""
        d = memory.shape[-1]
        kv = F.linear(memory, self.attn.in_proj_weight[d:], self.attn.in_proj_bias[d:])
        return kv[..., :d], kv[..., d:]

    def forward(self, q: Tensor, memory: Tensor | tuple[Tensor, Tensor], memory_mask: Tensor) -> Tensor:
        """q (B, M, d); memory (B, N, d), or its (keys, values); memory_mask (B, N), True = attend."""
        k, v = memory if isinstance(memory, tuple) else self.keys_values(memory)
        b, m, d = q.shape
        h = self.attn.num_heads
        query = F.linear(self.norm_q(q), self.attn.in_proj_weight[:d], self.attn.in_proj_bias[:d])
        heads = [x.reshape(b, x.shape[1], h, d // h).transpose(1, 2) for x in (query, k, v)]
        out = F.scaled_dot_product_attention(
            *heads,
            attn_mask=memory_mask[:, None, None],
            dropout_p=self.attn.dropout if self.training else 0.0,
        )
        out = self.attn.out_proj(out.transpose(1, 2).reshape(b, m, d))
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

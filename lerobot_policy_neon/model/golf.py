"""Golf head: Neon's regression decoder ("Parameter Golf v2").

ReLU² MLPs, RMSNorm, learned residual scales, a U-Net skip from the first to the last block and a
configurable soft-cap on the output. It predicts the whole (chunk_size, action_dim) chunk at once.

Conditioning on the backbone tokens:
- ``xattn``: chunk_size step queries (learned + proprio token) cross-attend to the tokens, then
  shared Golf MLP blocks act per step.
- ``pool``: a few learned queries attention-pool the tokens into one vector, Golf MLP blocks act
  on it and a linear layer emits the flattened chunk.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .layers import CrossAttention, GolfMLP, softcap
from .losses import chunk_mse
from .rtc import blend_prefix
from .streamed_keys import KeyValueMemory


class GolfHead(nn.Module):
    def __init__(
        self,
        dim: int,
        chunk_size: int,
        action_dim: int,
        *,
        conditioning: str = "xattn",
        n_blocks: int = 2,
        mlp_ratio: int = 2,
        n_heads: int = 8,
        n_xattn_layers: int = 2,
        cap: float = 5.0,
        dropout: float = 0.0,
        n_pool_queries: int = 4,
    ):
        super().__init__()
        self.chunk_size, self.action_dim, self.cap, self.conditioning = (
            chunk_size,
            action_dim,
            cap,
            conditioning,
        )
        n_queries = chunk_size if conditioning == "xattn" else n_pool_queries
        self.queries = nn.Parameter(torch.randn(n_queries, dim) * 0.02)
        self.xattn = nn.ModuleList(
            nn.ModuleList([CrossAttention(dim, n_heads, dropout), GolfMLP(dim, mlp_ratio, dropout)])
            for _ in range(n_xattn_layers if conditioning == "xattn" else 1)
        )
        if conditioning == "pool":
            self.pool_proj = nn.Linear(n_queries * dim, dim)
        self.blocks = nn.ModuleList(GolfMLP(dim, mlp_ratio, dropout) for _ in range(n_blocks))
        self.skip_scale = nn.Parameter(torch.zeros(dim))  # U-Net skip: first block -> last block
        self.norm_out = nn.RMSNorm(dim)
        out_dim = action_dim if conditioning == "xattn" else chunk_size * action_dim
        self.out = nn.Linear(dim, out_dim)
        self.rtc_processor = None  # LeRobot RTCProcessor set by the policy: its schedule shapes the blend

    def forward(self, memory: Tensor | KeyValueMemory, memory_mask: Tensor, cond: Tensor) -> Tensor:
        """memory (B, N, dim), or its keys and values per cross-attention layer (a streamed call,
        model/streamed_keys.py), + mask (B, N); cond (B, dim) (proprio etc.) -> (B, chunk, action_dim)."""
        b = cond.shape[0]
        h = self.queries[None].expand(b, -1, -1) + cond[:, None]
        for i, (attn, mlp) in enumerate(self.xattn):
            kv = memory.layers[i] if isinstance(memory, KeyValueMemory) else memory
            h = mlp(attn(h, kv, memory_mask))
        if self.conditioning == "pool":
            h = (self.pool_proj(h.flatten(1)) + cond)[:, None]
        first = None
        for i, blk in enumerate(self.blocks):
            h = blk(h)
            if i == 0:
                first = h
        if first is not None and len(self.blocks) > 1:
            h = h + self.skip_scale * first
        y = softcap(self.out(self.norm_out(h)), self.cap)
        return y.reshape(b, self.chunk_size, self.action_dim)

    def loss(
        self,
        memory: Tensor,
        memory_mask: Tensor,
        cond: Tensor,
        actions: Tensor,
        pad_mask: Tensor | None,
        dim_mask: Tensor | None = None,
    ) -> Tensor:
        """MSE over real (non-padded) chunk steps and valid columns; per sample (B,)."""
        return chunk_mse((self.forward(memory, memory_mask, cond) - actions).square(), pad_mask, dim_mask)

    def sample(
        self,
        memory: Tensor,
        memory_mask: Tensor,
        cond: Tensor,
        *,
        inference_delay: int | None = None,
        prev_chunk_left_over: Tensor | None = None,
        execution_horizon: int | None = None,
        **_: object,
    ) -> Tensor:
        """The regression chunk; with a left-over prefix (real-time chunking), its deterministic
        equivalent: the first `inference_delay` steps are the prefix and the next ones blend from the
        prefix into the new chunk with RTC's prefix weights, reaching the new chunk at
        `execution_horizon`."""
        chunk = self.forward(memory, memory_mask, cond)
        if prev_chunk_left_over is None:
            return chunk
        return blend_prefix(
            chunk, prev_chunk_left_over, inference_delay or 0, execution_horizon, self.rtc_processor
        )

"""Instruction-conditioned image tokens, after the frozen backbone (so cached features stay exact).

For backbones whose instruction has its own encoder (the torchvision family), the decoder would
otherwise see the words only as extra tokens beside the image and has no direct way to bind "red"
to a place in the picture. Kinds:
- ``film``: RT-1's recipe moved after the backbone: an attention pool over the word tokens gives
  per-channel scale and shift for every image token (identity at initialisation).
- ``xattn``: every image token cross-attends to the word tokens (one block), then an MLP.
- ``none``: image and word tokens side by side, as before.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .layers import CrossAttention, GolfMLP

FUSIONS = ("film", "xattn", "none")


class LanguageFusion(nn.Module):
    def __init__(self, kind: str, dim: int, heads: int):
        super().__init__()
        if kind not in FUSIONS:
            raise ValueError(f"language_fusion={kind!r}; expected one of {list(FUSIONS)}")
        self.kind = kind
        if kind == "film":
            self.query = nn.Parameter(torch.randn(1, 1, dim) * 0.02)
            self.pool = nn.MultiheadAttention(dim, heads, batch_first=True)
            self.to_film = nn.Sequential(
                nn.RMSNorm(dim), nn.Linear(dim, dim), nn.GELU(), nn.Linear(dim, 2 * dim)
            )
            nn.init.zeros_(self.to_film[-1].weight)
            nn.init.zeros_(self.to_film[-1].bias)
        elif kind == "xattn":
            self.attn, self.mlp = CrossAttention(dim, heads), GolfMLP(dim, 2)

    def forward(self, img: Tensor, txt: Tensor, txt_mask: Tensor) -> Tensor:
        """img (B, N, d), txt (B, L, d), txt_mask (B, L) -> conditioned img (B, N, d)."""
        if self.kind == "none":
            return img
        if self.kind == "xattn":
            return self.mlp(self.attn(img, txt, txt_mask))
        q = self.query.expand(img.shape[0], -1, -1)
        summary, _ = self.pool(q, txt, txt, key_padding_mask=~txt_mask, need_weights=False)
        gamma, beta = self.to_film(summary).chunk(2, dim=-1)
        return img * (1 + gamma) + beta

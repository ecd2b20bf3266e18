"""Instruction-conditioned decoding, after the frozen backbone (so cached features stay exact).

For backbones whose instruction has its own encoder (the torchvision family), the decoder would
otherwise see the words only as extra tokens beside the image, and its chunk queries, which know
only the robot's state, could not pick out "the red one" in a single attention step. Mechanisms,
joined with "+" in `NeonConfig.language_fusion`:
- ``query``: an attention pool over the word tokens is added to the decoder's conditioning (the
  chunk queries of the golf head, the time/AdaNorm embedding of the flow head), so the queries ask
  for what the words name when they attend to the image tokens.
- ``film``: RT-1's recipe moved after the backbone: the same pool gives a per-channel scale and
  shift for every image token.
- ``xattn``: every image token cross-attends to the word tokens (one block), then an MLP.
- ``none``: image and word tokens side by side, as before.
Every mechanism starts as the identity (zero-initialised output layers).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .layers import CrossAttention, GolfMLP

MECHANISMS = ("query", "film", "xattn")


def parse_fusion(spec: str) -> tuple[str, ...]:
    parts = tuple(p for p in spec.split("+") if p)
    if spec == "none":
        return ()
    bad = [p for p in parts if p not in MECHANISMS] or ([] if parts else [spec])
    if bad:
        raise ValueError(
            f"language_fusion={spec!r}: {bad} unknown; expected 'none' or a '+'-joined subset of {list(MECHANISMS)}"
        )
    return parts


def _zero_linear(i: int, o: int) -> nn.Linear:
    lin = nn.Linear(i, o)
    nn.init.zeros_(lin.weight)
    nn.init.zeros_(lin.bias)
    return lin


class LanguageFusion(nn.Module):
    def __init__(self, spec: str, dim: int, heads: int):
        super().__init__()
        self.kinds = parse_fusion(spec)
        if "query" in self.kinds or "film" in self.kinds:
            self.pool_query = nn.Parameter(torch.randn(1, 1, dim) * 0.02)
            self.pool = nn.MultiheadAttention(dim, heads, batch_first=True)
            self.pool_norm = nn.RMSNorm(dim)
        if "query" in self.kinds:
            self.to_cond = _zero_linear(dim, dim)
        if "film" in self.kinds:
            self.to_film = nn.Sequential(nn.Linear(dim, dim), nn.GELU(), _zero_linear(dim, 2 * dim))
        if "xattn" in self.kinds:
            self.attn, self.mlp = CrossAttention(dim, heads), GolfMLP(dim, 2)

    @property
    def affine(self) -> bool:
        """True when the image tokens change only by a per-channel scale and shift from the words
        (no ``xattn``): their keys and values can then be computed frame by frame ahead
        (model/streamed_keys.py)."""
        return "xattn" not in self.kinds

    def from_words(self, txt: Tensor, txt_mask: Tensor) -> tuple[Tensor | None, Tensor | None, Tensor | None]:
        """The words' FiLM scale and shift for the image tokens (B, d) each, and their addition to the
        decoder's conditioning (B, d); None for what the mechanisms do not use."""
        gamma = beta = cond = None
        if hasattr(self, "pool"):
            q = self.pool_query.expand(txt.shape[0], -1, -1)
            summary, _ = self.pool(q, txt, txt, key_padding_mask=~txt_mask, need_weights=False)
            summary = self.pool_norm(summary[:, 0])
            if "query" in self.kinds:
                cond = self.to_cond(summary)
            if "film" in self.kinds:
                gamma, beta = self.to_film(summary).chunk(2, dim=-1)
        return gamma, beta, cond

    def forward(self, img: Tensor, txt: Tensor, txt_mask: Tensor) -> tuple[Tensor, Tensor | None]:
        """img (B, N, d), txt (B, L, d), txt_mask (B, L) -> conditioned img (B, N, d) and an
        addition to the decoder's conditioning (B, d), or None."""
        gamma, beta, cond = self.from_words(txt, txt_mask)
        if gamma is not None:
            img = img * (1 + gamma[:, None]) + beta[:, None]
        if "xattn" in self.kinds:
            img = self.mlp(self.attn(img, txt, txt_mask))
        return img, cond

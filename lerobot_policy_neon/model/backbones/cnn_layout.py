"""The CNN family's token layout and its projection, shared by the backbone, the decoder and the
feature cache (which needs no backbone built).

Image tokens carry C_img CNN features, then POS_DIM channels of a fixed sinusoidal code of (frame,
camera, row, column), then C_text zeros; instruction tokens carry C_img + POS_DIM zeros, then one
word piece's state. The decoder's token projection is one linear layer over that width; the
functions here apply it block by block, skipping the zeros (the same result up to float rounding).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

POS_DIM = 32  # 4 axes (frame, camera, row, column) x 8 sinusoid channels


def _sinusoid(idx: Tensor, dim: int) -> Tensor:
    freqs = torch.exp(torch.arange(dim // 2, dtype=torch.float32) * (-math.log(100.0) / (dim // 2)))
    ang = idx.float()[:, None] * freqs[None]
    return torch.cat([ang.sin(), ang.cos()], dim=-1)


def text_hidden(text_states: Tensor, c_img: int) -> Tensor:
    """Instruction states (B, L, C_text) in the shared hidden layout (zeros over image and position)."""
    return torch.cat([text_states.new_zeros(*text_states.shape[:2], c_img + POS_DIM), text_states], dim=-1)


def frame_columns(frame_feats: Tensor, linear: nn.Linear) -> Tensor:
    """Per-frame features (..., n, C_img) times the image columns of `linear`'s weight."""
    return frame_feats @ linear.weight[:, : frame_feats.shape[-1]].T


def position_bias(t: int, v: int, n: int, linear: nn.Linear, c_img: int) -> Tensor:
    """The part of `linear` over `assemble`'s image tokens that does not depend on the frame: the
    position columns times each token's code, plus the bias; (t*v*n, d) for a t-frame, v-camera
    window of n tokens per frame."""
    side = round(n**0.5)
    pos = position_code(t, v, side, n // side, linear.weight.device).to(linear.weight.dtype)
    return pos @ linear.weight[:, c_img : c_img + POS_DIM].T + linear.bias


def project_window(projected: Tensor, token_proj: nn.Sequential, c_img: int) -> Tensor:
    """Per-frame `frame_columns` outputs (B, T, V, n, d) -> the window's projected image tokens
    (B, T*V*n, d): `token_proj` over `assemble`'s image tokens without multiplying their zero
    instruction columns (for MobileNetV2-s16, 96 + 32 of 512 columns are not zero)."""
    linear, norm = token_proj
    b, t, v, n, d = projected.shape
    return norm(projected.reshape(b, t * v * n, d) + position_bias(t, v, n, linear, c_img))


def project_words(text_states: Tensor, token_proj: nn.Sequential) -> Tensor:
    """`token_proj` over the instruction tokens (B, L, C_text) in the shared layout, from their own
    (last) columns of the weight: the image and position columns meet only zeros there."""
    linear, norm = token_proj
    c_text = text_states.shape[-1]
    return norm(text_states.to(linear.weight.dtype) @ linear.weight[:, -c_text:].T + linear.bias)


def position_code(t: int, v: int, h: int, w: int, device) -> Tensor:
    """Fixed sinusoidal code of (frame, camera, row, column) per image token: (t*v*h*w, POS_DIM)."""
    grid = torch.stack(
        torch.meshgrid(torch.arange(t), torch.arange(v), torch.arange(h), torch.arange(w), indexing="ij"),
        dim=-1,
    ).reshape(-1, 4)
    return torch.cat([_sinusoid(grid[:, i], POS_DIM // 4) for i in range(4)], dim=-1).to(device)

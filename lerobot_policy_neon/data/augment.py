"""Deterministic image augmentation for cached views.

Exact feature caching and on-the-fly augmentation exclude each other: a cached feature is the
backbone's output for one fixed image. Instead the cache can hold K augmented views per frame; the
augmentation is drawn once per (episode, view) so every frame of a window shares the same crop and
colour change, and rebuilding the cache reproduces it bit for bit.
"""

from __future__ import annotations

import torch
import torchvision.transforms.v2.functional as TF


def augment(frames: torch.Tensor, episode: int, view: int) -> torch.Tensor:
    """frames (..., C, H, W) in [0, 1] -> a random-resized-crop + colour-jittered copy."""
    g = torch.Generator().manual_seed(1_000_003 * int(episode) + int(view))
    u = torch.rand(6, generator=g).tolist()
    h, w = frames.shape[-2:]
    scale = 0.8 + 0.2 * u[0]
    ch, cw = max(1, round(h * scale)), max(1, round(w * scale))
    top, left = round((h - ch) * u[1]), round((w - cw) * u[2])
    out = TF.resized_crop(frames, top, left, ch, cw, [h, w], antialias=True)
    out = TF.adjust_brightness(out, 0.8 + 0.4 * u[3])
    out = TF.adjust_contrast(out, 0.8 + 0.4 * u[4])
    return TF.adjust_saturation(out, 0.8 + 0.4 * u[5]).clamp(0, 1)

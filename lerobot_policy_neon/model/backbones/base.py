"""The backbone interface: a frozen foundation model that turns a frame window + text into tokens."""

from __future__ import annotations

import torch
from torch import Tensor, nn


def resize_frames(img: Tensor, size: int) -> Tensor:
    """(..., C, H, W) -> (..., C, size, size), bilinear with antialiasing (no-op at the right size).
    The policy (live frames) and the feature cache (dataset frames) must resize identically."""
    if img.shape[-2:] == (size, size):
        return img
    lead = img.shape[:-3]
    out = torch.nn.functional.interpolate(
        img.reshape(-1, *img.shape[-3:]).float(),
        size=(size, size),
        mode="bilinear",
        antialias=True,
        align_corners=False,
    )
    return out.reshape(*lead, *out.shape[-3:])


class Backbone(nn.Module):
    """`encode(frames, text) -> (tokens, mask)`.

    frames: (B, T, V, C, H, W) float in [0, 1] (T frames of V cameras, oldest first).
    text: B instructions; audio: optional (B, samples) 16 kHz mono waveform.
    tokens: (B, N, hidden_size); mask: (B, N) bool, True where a token is real (not padding and
    not prompt boilerplate). A frozen backbone stays in eval mode and never builds a graph.
    """

    family: str = ""
    hidden_size: int = 0
    frozen: bool = True
    # True when the weights come from a pretrained source (Hub id, local checkpoint, torchvision
    # weights) and so are not duplicated into the policy checkpoint; False for random twins.
    pretrained_source: bool = False
    # True when a frame's features do not depend on the rest of the window (CNN per frame): the
    # feature cache then stores frames and assembles windows at lookup time.
    per_frame: bool = False
    # True when the instruction has its own encoder (torchvision family): `encode_split` then
    # returns image and instruction tokens apart, so the decoder can fuse them itself; the video
    # language models fuse words and pixels inside the frozen model.
    separates_text: bool = False

    def code_built_processor(self):
        """A tokenizer/processor built in code (tiny twins), saved into checkpoints; else None."""
        return None

    def identity(self) -> dict:
        """Everything that changes the features, for cache keys and model cards."""
        raise NotImplementedError

    def encode(self, frames: Tensor, text: list[str], audio: Tensor | None = None) -> tuple[Tensor, Tensor]:
        raise NotImplementedError

    def encode_split(self, frames: Tensor, text: list[str]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """(image tokens, mask, instruction tokens, mask) for families with `separates_text`."""
        raise NotImplementedError(f"{self.family} fuses the instruction into its tokens itself")

    def split(self, frames: Tensor, text: list[str]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """`encode_split` without a graph when frozen."""
        if self.frozen:
            with torch.no_grad():
                return self.encode_split(frames, text)
        return self.encode_split(frames, text)

    def freeze(self) -> Backbone:
        for p in self.parameters():
            p.requires_grad_(False)
        self.frozen = True
        return super().train(False)

    def train(self, mode: bool = True) -> Backbone:
        # A frozen backbone stays in eval mode even while the policy trains (no dropout, fixed norms).
        return super().train(False if self.frozen else mode)

    def forward(self, frames: Tensor, text: list[str], audio: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """`audio` (B, samples) 16 kHz mono, for families that hear (Qwen2.5-Omni) or an audio encoder."""
        kw = {} if audio is None else {"audio": audio}
        if self.frozen:
            with torch.no_grad():
                return self.encode(frames, text, **kw)
        return self.encode(frames, text, **kw)

"""CPU/edge family: a frozen ImageNet CNN per frame (spatial tokens) + a frozen sentence encoder.

Token layout (hidden_size = C_img + 32 + C_text): image tokens carry CNN features, then a fixed
sinusoidal code of (frame, camera, row, column), then zeros; the single instruction token carries
zeros, then the sentence embedding. Disjoint channel blocks let one linear projection in the decoder
treat both kinds of token, and the position code makes frame order visible to the decoder.
"""

from __future__ import annotations

import math

import torch
import torchvision
from torch import Tensor, nn

from .base import Backbone
from .sentence_encoder import SentenceEncoder

# arch -> (constructor, ImageNet weights enum name, channels, trunk extractor)
ARCHS = {
    "mobilenet_v2": ("mobilenet_v2", "IMAGENET1K_V1", 1280, lambda m: m.features),
    "resnet18": ("resnet18", "IMAGENET1K_V1", 512, lambda m: nn.Sequential(*list(m.children())[:-2])),
    "resnet34": ("resnet34", "IMAGENET1K_V1", 512, lambda m: nn.Sequential(*list(m.children())[:-2])),
    "efficientnet_b0": ("efficientnet_b0", "IMAGENET1K_V1", 1280, lambda m: m.features),
}
POS_DIM = 32  # 4 axes (frame, camera, row, column) x 8 sinusoid channels


def _sinusoid(idx: Tensor, dim: int) -> Tensor:
    freqs = torch.exp(torch.arange(dim // 2, dtype=torch.float32) * (-math.log(100.0) / (dim // 2)))
    ang = idx.float()[:, None] * freqs[None]
    return torch.cat([ang.sin(), ang.cos()], dim=-1)


class TorchvisionBackbone(Backbone):
    family = "torchvision"

    def __init__(
        self, arch: str, text_encoder: str, pretrained: bool = True, text_revision: str | None = None
    ):
        super().__init__()
        if arch not in ARCHS:
            raise ValueError(
                f"torchvision backbone {arch!r} is not supported; expected one of {sorted(ARCHS)}"
            )
        ctor, weights, channels, trunk = ARCHS[arch]
        model = getattr(torchvision.models, ctor)(weights=weights if pretrained else None)
        self.arch, self.pretrained = arch, pretrained
        self.trunk = trunk(model)
        self.text = SentenceEncoder(text_encoder, revision=text_revision)
        self.c_img, self.c_text = channels, self.text.hidden_size
        self.hidden_size = channels + POS_DIM + self.c_text
        # Only pretrained parts stay out of the checkpoint; a random trunk or tiny text model is saved.
        self.pretrained_source = pretrained and self.text.pretrained_source
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        self.freeze()

    def identity(self) -> dict:
        return {
            "family": self.family,
            "id": f"torchvision:{self.arch}",
            "weights": "IMAGENET1K_V1" if self.pretrained else "random",
            "text_encoder": self.text.name,
            "text_revision": self.text.revision,
        }

    def _position_code(self, t: int, v: int, h: int, w: int, device) -> Tensor:
        grid = torch.stack(
            torch.meshgrid(torch.arange(t), torch.arange(v), torch.arange(h), torch.arange(w), indexing="ij"),
            dim=-1,
        ).reshape(-1, 4)
        code = torch.cat([_sinusoid(grid[:, i], POS_DIM // 4) for i in range(4)], dim=-1)
        return code.to(device)  # (t*v*h*w, POS_DIM)

    def encode(self, frames: Tensor, text: list[str]) -> tuple[Tensor, Tensor]:
        b, t, v, c, h, w = frames.shape
        x = (frames.reshape(b * t * v, c, h, w) - self.mean) / self.std
        feat = self.trunk(x.to(self.mean.dtype))  # (b t v, C, h', w')
        hh, ww = feat.shape[-2:]
        img = feat.reshape(b, t, v, self.c_img, hh, ww).permute(0, 1, 2, 4, 5, 3).reshape(b, -1, self.c_img)
        pos = self._position_code(t, v, hh, ww, img.device).to(img.dtype).expand(b, -1, -1)
        img_tokens = torch.cat([img, pos, img.new_zeros(b, img.shape[1], self.c_text)], dim=-1)
        txt = self.text(text).to(img.dtype)
        txt_token = torch.cat([img.new_zeros(b, 1, self.c_img + POS_DIM), txt[:, None]], dim=-1)
        tokens = torch.cat([img_tokens, txt_token], dim=1)
        return tokens, torch.ones(tokens.shape[:2], dtype=torch.bool, device=tokens.device)

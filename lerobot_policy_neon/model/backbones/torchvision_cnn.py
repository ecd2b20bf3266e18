"""CPU/edge family: a frozen ImageNet CNN per frame (spatial tokens) + a frozen sentence encoder.

Token layout (hidden_size = C_img + 32 + C_text): image tokens carry CNN features, then a fixed
sinusoidal code of (frame, camera, row, column), then zeros; instruction tokens carry zeros, then
the sentence encoder's state of one word piece each (`text_tokens=True`, padding masked) or the one
pooled sentence embedding (`text_tokens=False`). Disjoint channel blocks let one linear projection
in the decoder treat both kinds of token, and the position code makes frame order visible to it.
Image and instruction tokens are kept apart (`encode_split`) so the decoder can condition the
image tokens on the words (model/fusion.py) after the frozen backbone, which keeps caches exact.
"""

from __future__ import annotations

import torch
import torchvision
from torch import Tensor, nn

from .base import Backbone
from .cnn_layout import POS_DIM, position_code, text_hidden
from .sentence_encoder import SentenceEncoder

# arch -> (constructor, ImageNet weights enum name, channels, trunk extractor)
ARCHS = {
    "mobilenet_v2": ("mobilenet_v2", "IMAGENET1K_V1", 1280, lambda m: m.features),
    "resnet18": ("resnet18", "IMAGENET1K_V1", 512, lambda m: nn.Sequential(*list(m.children())[:-2])),
    "resnet34": ("resnet34", "IMAGENET1K_V1", 512, lambda m: nn.Sequential(*list(m.children())[:-2])),
    "efficientnet_b0": ("efficientnet_b0", "IMAGENET1K_V1", 1280, lambda m: m.features),
    # MobileNetV2 cut before its last downsampling (stride 16): a 128 px frame gives an 8x8 map
    # (16 px per token) instead of 4x4, finer places from fewer channels per token.
    "mobilenet_v2_s16": ("mobilenet_v2", "IMAGENET1K_V1", 96, lambda m: m.features[:14]),
}


class TorchvisionBackbone(Backbone):
    family = "torchvision"
    per_frame = True  # features of a frame do not depend on its window: the cache stores frames
    separates_text = True  # instruction tokens come from their own encoder, after the image tokens

    def __init__(
        self,
        arch: str,
        text_encoder: str,
        pretrained: bool = True,
        text_revision: str | None = None,
        name: str | None = None,
        saved_processor: str | None = None,
        token_pool: int = 1,
        text_tokens: bool = True,
    ):
        super().__init__()
        if arch not in ARCHS:
            raise ValueError(
                f"torchvision backbone {arch!r} is not supported; expected one of {sorted(ARCHS)}"
            )
        ctor, weights, channels, trunk = ARCHS[arch]
        model = getattr(torchvision.models, ctor)(weights=weights if pretrained else None)
        self.arch, self.pretrained, self.name = arch, pretrained, name or f"torchvision:{arch}"
        self.trunk = trunk(model)
        self.token_pool = token_pool  # average-pool the feature map k x k: k^2 fewer tokens per frame
        self.text_tokens = text_tokens
        self.text = SentenceEncoder(text_encoder, revision=text_revision, saved_tokenizer=saved_processor)
        self.c_img, self.c_text = channels, self.text.hidden_size
        self.hidden_size = channels + POS_DIM + self.c_text
        # Only pretrained parts stay out of the checkpoint; a random trunk or tiny text model is saved.
        self.pretrained_source = pretrained and self.text.pretrained_source
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        self.freeze()

    def code_built_processor(self):
        return None if self.text.pretrained_source else self.text.tokenizer

    def identity(self) -> dict:
        return {
            "family": self.family,
            "id": self.name,
            "arch": self.arch,
            "weights": "IMAGENET1K_V1" if self.pretrained else "random",
            "text_encoder": self.text.name,
            "text_revision": self.text.revision,
            "token_pool": self.token_pool,
            "text_tokens": self.text_tokens,
        }

    def encode_frames(self, frames: Tensor) -> Tensor:
        """(B, V, C, H, W) in [0, 1] -> per-frame CNN features (B, V, h'*w', C_img)."""
        b, v, c, h, w = frames.shape
        x = (frames.reshape(b * v, c, h, w).to(self.mean.dtype) - self.mean) / self.std
        feat = self.trunk(x)
        if self.token_pool > 1:
            feat = torch.nn.functional.avg_pool2d(feat, self.token_pool, ceil_mode=True)
        return feat.flatten(2).transpose(1, 2).reshape(b, v, -1, self.c_img)

    def embed_text(self, text: list[str]) -> tuple[Tensor, Tensor]:
        """Instruction states (B, L, C_text) and mask (B, L): word pieces, or L = 1 pooled vector."""
        if self.text_tokens:
            return self.text.token_states(text)
        emb = self.text(text)[:, None]
        return emb, torch.ones(emb.shape[:2], dtype=torch.bool, device=emb.device)

    @staticmethod
    def assemble(
        frame_feats: Tensor, text_states: Tensor, text_mask: Tensor
    ) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Per-frame features (B, T, V, n, C_img) + instruction states (B, L, C_text) -> image tokens,
        their mask, instruction tokens, their mask (all in the shared hidden layout)."""
        b, t, v, n, c_img = frame_feats.shape
        side = round(n**0.5)
        img = frame_feats.reshape(b, t * v * n, c_img)
        pos = position_code(t, v, side, n // side, img.device).to(img.dtype).expand(b, -1, -1)
        c_text = text_states.shape[-1]
        img_tokens = torch.cat([img, pos, img.new_zeros(b, img.shape[1], c_text)], dim=-1)
        txt_tokens = text_hidden(text_states.to(img.dtype), c_img)
        img_mask = torch.ones(img_tokens.shape[:2], dtype=torch.bool, device=img.device)
        return img_tokens, img_mask, txt_tokens, text_mask.to(img.device)

    def window_features(self, frames: Tensor) -> Tensor:
        """(B, T, V, C, H, W) frames -> per-frame CNN features (B, T, V, n, C_img), without a graph."""
        b, t = frames.shape[:2]
        with torch.no_grad():
            feats = self.encode_frames(frames.flatten(0, 1))
        return feats.reshape(b, t, *feats.shape[1:])

    def encode_split(self, frames: Tensor, text: list[str]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        return self.assemble(self.window_features(frames), *self.embed_text(text))

    def encode(self, frames: Tensor, text: list[str], audio: Tensor | None = None) -> tuple[Tensor, Tensor]:
        img, img_mask, txt, txt_mask = self.encode_split(frames, text)
        return torch.cat([img, txt], dim=1), torch.cat([img_mask, txt_mask], dim=1)

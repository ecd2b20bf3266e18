"""Backbone families behind one interface, chosen by `NeonConfig.backbone`.

`torchvision:<arch>` -> CNN + sentence encoder; `tiny:<family>` -> random twin built in code;
anything else is a Hub id or local path whose checkpoint config (`model_type`) picks the family.
"""

from __future__ import annotations

import torch

from .base import Backbone

# checkpoint config `model_type` -> family
MODEL_TYPES = {"qwen2_5_vl": "qwen2_5_vl"}
TINY = {"tiny:qwen2_5_vl": "qwen2_5_vl", "tiny:torchvision": "torchvision"}


def detect_family(backbone: str, revision: str | None = None) -> str:
    if backbone.startswith("torchvision:"):
        return "torchvision"
    if backbone.startswith("tiny:"):
        if backbone not in TINY:
            raise ValueError(f"Unknown tiny twin {backbone!r}; expected one of {sorted(TINY)}")
        return TINY[backbone]
    from transformers import AutoConfig

    model_type = AutoConfig.from_pretrained(backbone, revision=revision).model_type
    if model_type not in MODEL_TYPES:
        raise ValueError(
            f"Backbone {backbone!r} has architecture model_type={model_type!r}, which Neon does not support; "
            f"supported: {sorted(MODEL_TYPES)} (or torchvision:<arch>, {sorted(TINY)})"
        )
    return MODEL_TYPES[model_type]


def build_backbone(cfg, saved_processor: str | None = None) -> Backbone:
    """Build the frozen backbone a NeonConfig names (downloads only for Hub ids not in the cache).
    Random twins are seeded, so the same config always gives the same weights; `saved_processor`
    is a checkpoint's copy of a tokenizer/processor that was built in code."""
    with torch.random.fork_rng():
        torch.manual_seed(0)
        return _build(cfg, saved_processor)


def _build(cfg, saved_processor: str | None) -> Backbone:
    family = cfg.backbone_family or detect_family(cfg.backbone, cfg.backbone_revision)
    if family == "torchvision":
        from .torchvision_cnn import TorchvisionBackbone

        if cfg.backbone == "tiny:torchvision":
            # A random ResNet18 keeps signal through depth (random MobileNetV2 features vanish).
            return TorchvisionBackbone(
                "resnet18",
                "tiny:bert",
                pretrained=False,
                name=cfg.backbone,
                saved_processor=saved_processor,
                token_pool=cfg.token_pool,
            )
        arch = cfg.backbone.removeprefix("torchvision:")
        return TorchvisionBackbone(
            arch,
            cfg.text_encoder,
            pretrained=cfg.pretrained_backbone_weights,
            name=cfg.backbone,
            saved_processor=saved_processor,
            token_pool=cfg.token_pool,
        )
    if family == "qwen2_5_vl":
        from .qwen2_5_vl import QwenVideoBackbone

        return QwenVideoBackbone(
            cfg.backbone,
            cfg.backbone_revision,
            cfg.select_layer,
            cfg.backbone_dtype,
            cfg.image_size,
            saved_processor=saved_processor,
        )
    raise ValueError(f"backbone_family={family!r} is not supported; expected one of torchvision, qwen2_5_vl")


def has_pretrained_source(cfg) -> bool:
    """Whether the backbone's weights can be rebuilt from a public source (so need not be saved)."""
    if cfg.backbone.startswith("tiny:"):
        return False
    if cfg.backbone.startswith("torchvision:"):
        return cfg.pretrained_backbone_weights and not cfg.text_encoder.startswith("tiny:")
    return True


__all__ = ["Backbone", "build_backbone", "detect_family", "has_pretrained_source"]

"""Backbone families behind one interface, chosen by `NeonConfig.backbone`.

`torchvision:<arch>` -> CNN + sentence encoder; `tiny:<family>` -> random twin built in code;
anything else is a Hub id or local path whose checkpoint config (`model_type`) picks the family.
"""

from __future__ import annotations

import torch

from .base import Backbone

# checkpoint config `model_type` -> family
MODEL_TYPES = {
    "qwen2_5_vl": "qwen2_5_vl",  # Qwen2.5-VL-3B/7B, Cosmos-Reason1-7B
    "qwen3_vl": "qwen3_vl",  # Qwen3-VL, Cosmos-Reason2-2B/8B
    "qwen2_5_omni": "qwen2_5_omni",  # Qwen2.5-Omni-3B/7B (the thinker is loaded)
    "qwen2_5_omni_thinker": "qwen2_5_omni",
    "smolvlm": "smolvlm",  # SmolVLM2 Video-Instruct
}
TINY = {
    "tiny:qwen2_5_vl": "qwen2_5_vl",
    "tiny:qwen3_vl": "qwen3_vl",
    "tiny:qwen2_5_omni": "qwen2_5_omni",
    "tiny:smolvlm": "smolvlm",
    "tiny:torchvision": "torchvision",
}
FAMILIES = ("torchvision", "qwen2_5_vl", "qwen3_vl", "qwen2_5_omni", "smolvlm")


def _hf_family_class(family: str):
    if family == "qwen2_5_vl":
        from .qwen2_5_vl import QwenVideoBackbone as cls
    elif family == "qwen3_vl":
        from .qwen3_vl import Qwen3VideoBackbone as cls
    elif family == "qwen2_5_omni":
        from .qwen2_5_omni import QwenOmniBackbone as cls
    elif family == "smolvlm":
        from .smolvlm import SmolVLMBackbone as cls
    else:
        raise ValueError(f"backbone_family={family!r} is not supported; expected one of {list(FAMILIES)}")
    return cls


def detect_family(backbone: str, revision: str | None = None) -> str:
    if backbone.startswith("torchvision:"):
        return "torchvision"
    if backbone.startswith("tiny:"):
        if backbone not in TINY:
            raise ValueError(f"Unknown tiny twin {backbone!r}; expected one of {sorted(TINY)}")
        return TINY[backbone]
    from transformers import PretrainedConfig

    # the raw config.json, so thinker-only exports (model_type qwen2_5_omni_thinker) resolve too
    model_type = PretrainedConfig.get_config_dict(backbone, revision=revision)[0].get("model_type")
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
    if family == "torchvision" and cfg.narrate:
        raise ValueError(
            f"narrate=True needs a language model to narrate with; {cfg.backbone} (torchvision family) "
            f"has none: use a VLM family ({', '.join(FAMILIES[1:])}) or narrate=False"
        )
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
                text_tokens=cfg.text_tokens,
            )
        arch = cfg.backbone.removeprefix("torchvision:")
        return TorchvisionBackbone(
            arch,
            cfg.text_encoder,
            pretrained=cfg.pretrained_backbone_weights,
            name=cfg.backbone,
            saved_processor=saved_processor,
            token_pool=cfg.token_pool,
            text_tokens=cfg.text_tokens,
        )
    return _hf_family_class(family)(
        cfg.backbone,
        cfg.backbone_revision,
        cfg.select_layer,
        cfg.backbone_dtype,
        cfg.image_size,
        cfg.video_fps,
        device_map=cfg.backbone_device_map,
        quantization=cfg.backbone_quantization,
        attn_implementation=cfg.backbone_attn_implementation,
        saved_processor=saved_processor,
        features=cfg.backbone_features,
        narration=_narration(cfg),
    )


def _narration(cfg) -> dict | None:
    if not cfg.narrate:
        return None
    return {
        "speech": cfg.speech,
        "max_tokens": cfg.narration_max_tokens,
        "speech_tokens": cfg.speech_max_tokens,
        "speaker": cfg.speaker,
    }


def has_pretrained_source(cfg) -> bool:
    """Whether the backbone's weights can be rebuilt from a public source (so need not be saved)."""
    if cfg.backbone.startswith("tiny:"):
        return False
    if cfg.backbone.startswith("torchvision:"):
        return cfg.pretrained_backbone_weights and not cfg.text_encoder.startswith("tiny:")
    return True


__all__ = ["Backbone", "build_backbone", "detect_family", "has_pretrained_source"]

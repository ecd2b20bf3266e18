"""Qwen2.5-VL (3B/7B; Cosmos-Reason1-7B shares the architecture) as a frozen video backbone.

Each camera's clip goes in as one *video* (temporal patches of 2 frames, timed by `fps`), the
instruction follows.
"""

from __future__ import annotations

from torch import Tensor
from transformers import (
    Qwen2_5_VLConfig,
    Qwen2_5_VLForConditionalGeneration,
    Qwen2_5_VLProcessor,
    Qwen2VLImageProcessor,
    Qwen2VLVideoProcessor,
)

from .hf_base import HFVideoBackbone
from .tiny_tokenizer import build_char_tokenizer

SPECIAL = [
    "<|endoftext|>",
    "<unk>",
    "<|im_start|>",
    "<|im_end|>",
    "<|vision_start|>",
    "<|vision_end|>",
    "<|image_pad|>",
    "<|video_pad|>",
]
VIDEO_SLOT = "<|vision_start|><|video_pad|><|vision_end|>"


def tiny_text_config(tokenizer, **extra) -> dict:
    """A 4-layer, 64-wide Qwen-style decoder for the tiny twins."""
    return dict(
        vocab_size=len(tokenizer),
        hidden_size=64,
        intermediate_size=128,
        num_hidden_layers=4,
        num_attention_heads=4,
        num_key_value_heads=2,
        max_position_embeddings=4096,
        pad_token_id=tokenizer.pad_token_id,
        **extra,
    )


def tiny_qwen_vision_config(patch_size: int = 14, **extra) -> dict:
    return dict(
        depth=2,
        hidden_size=32,
        intermediate_size=64,
        num_heads=2,
        out_hidden_size=64,
        patch_size=patch_size,
        spatial_merge_size=2,
        temporal_patch_size=2,
        **extra,
    )


class QwenVideoBackbone(HFVideoBackbone):
    family = "qwen2_5_vl"
    tiny_id = "tiny:qwen2_5_vl"
    model_class = Qwen2_5_VLForConditionalGeneration

    @staticmethod
    def tiny_processor():
        tok = build_char_tokenizer(SPECIAL, pad_token="<|endoftext|>", unk_token="<unk>")
        kw = dict(patch_size=14, temporal_patch_size=2, merge_size=2)
        return Qwen2_5_VLProcessor(
            image_processor=Qwen2VLImageProcessor(**kw),
            tokenizer=tok,
            video_processor=Qwen2VLVideoProcessor(**kw),
        )

    @staticmethod
    def tiny_config(processor):
        tok = processor.tokenizer
        ids = {t: tok.convert_tokens_to_ids(t) for t in SPECIAL}
        text = tiny_text_config(
            tok,
            rope_parameters={"rope_type": "default", "rope_theta": 1e6, "mrope_section": [2, 2, 4]},
            bos_token_id=ids["<|endoftext|>"],
            eos_token_id=ids["<|im_end|>"],
        )
        vision = tiny_qwen_vision_config(window_size=56, fullatt_block_indexes=[1], tokens_per_second=2)
        return Qwen2_5_VLConfig(
            text_config=text,
            vision_config=vision,
            image_token_id=ids["<|image_pad|>"],
            video_token_id=ids["<|video_pad|>"],
            vision_start_token_id=ids["<|vision_start|>"],
            vision_end_token_id=ids["<|vision_end|>"],
        )

    def prompts(self, text: list[str], n_cameras: int) -> list[str]:
        return [f"{self.prompt_prefix}{VIDEO_SLOT * n_cameras}{t}<|im_end|>\n" for t in text]

    def model_inputs(self, frames: Tensor, text: list[str], audio: Tensor | None) -> dict:
        return dict(
            self.processor(
                text=self.prompts(text, frames.shape[2]),
                videos=self.clips(frames),
                padding=True,
                return_tensors="pt",
                videos_kwargs={**self.video_kwargs(), "fps": self.fps},
            )
        )

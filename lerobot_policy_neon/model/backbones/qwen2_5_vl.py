"""Qwen2.5-VL (3B/7B; Cosmos-Reason1-7B shares the architecture) as a frozen video backbone.

Each camera's clip goes in as one *video* (temporal patches of 2 frames), the instruction follows.
Hidden states come from `select_layer`; decoder layers above it (and the LM head) are dropped so
they are never computed. Tokens are masked to the real video + instruction tokens (no padding, no
chat boilerplate).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from transformers import (
    AutoProcessor,
    Qwen2_5_VLConfig,
    Qwen2_5_VLForConditionalGeneration,
    Qwen2_5_VLProcessor,
    Qwen2VLImageProcessor,
    Qwen2VLVideoProcessor,
)

from .base import Backbone
from .tiny_tokenizer import build_char_tokenizer

TINY_ID = "tiny:qwen2_5_vl"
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
PROMPT_PREFIX = "<|im_start|>user\n"
VIDEO_SLOT = "<|vision_start|><|video_pad|><|vision_end|>"
_DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16, "float16": torch.float16}


def tiny_processor() -> Qwen2_5_VLProcessor:
    tok = build_char_tokenizer(SPECIAL, pad_token="<|endoftext|>", unk_token="<unk>")
    kw = dict(patch_size=14, temporal_patch_size=2, merge_size=2)
    return Qwen2_5_VLProcessor(
        image_processor=Qwen2VLImageProcessor(**kw),
        tokenizer=tok,
        video_processor=Qwen2VLVideoProcessor(**kw),
    )


def tiny_config(tokenizer) -> Qwen2_5_VLConfig:
    ids = {t: tokenizer.convert_tokens_to_ids(t) for t in SPECIAL}
    return Qwen2_5_VLConfig(
        text_config=dict(
            vocab_size=len(tokenizer),
            hidden_size=64,
            intermediate_size=128,
            num_hidden_layers=4,
            num_attention_heads=4,
            num_key_value_heads=2,
            max_position_embeddings=4096,
            rope_parameters={"rope_type": "default", "rope_theta": 1e6, "mrope_section": [2, 2, 4]},
            bos_token_id=ids["<|endoftext|>"],
            eos_token_id=ids["<|im_end|>"],
            pad_token_id=ids["<|endoftext|>"],
        ),
        vision_config=dict(
            depth=2,
            hidden_size=32,
            intermediate_size=64,
            num_heads=2,
            out_hidden_size=64,
            patch_size=14,
            spatial_merge_size=2,
            temporal_patch_size=2,
            window_size=56,
            fullatt_block_indexes=[1],
            tokens_per_second=2,
        ),
        image_token_id=ids["<|image_pad|>"],
        video_token_id=ids["<|video_pad|>"],
        vision_start_token_id=ids["<|vision_start|>"],
        vision_end_token_id=ids["<|vision_end|>"],
    )


class QwenVideoBackbone(Backbone):
    family = "qwen2_5_vl"

    def __init__(
        self,
        name: str,
        revision: str | None,
        select_layer: int | None,
        dtype: str = "float32",
        image_size: int = 224,
        truncate: bool = True,
        saved_processor: str | None = None,
    ):
        super().__init__()
        self.name, self.revision, self.image_size = name, revision, image_size
        if name == TINY_ID:
            # the copy saved in a checkpoint wins over the one built in code
            self.processor = (
                Qwen2_5_VLProcessor.from_pretrained(saved_processor) if saved_processor else tiny_processor()
            )
            full = Qwen2_5_VLForConditionalGeneration(tiny_config(self.processor.tokenizer)).to(
                _DTYPES[dtype]
            )
            self.pretrained_source = False
        else:
            self.processor = AutoProcessor.from_pretrained(name, revision=revision)
            full = Qwen2_5_VLForConditionalGeneration.from_pretrained(
                name, revision=revision, dtype=_DTYPES[dtype]
            )
            self.pretrained_source = True
        self.dtype_name = dtype
        self.model = full.model  # vision tower + language model; the LM head is dropped
        n_layers = self.model.config.text_config.num_hidden_layers
        layer = n_layers // 2 if select_layer is None else select_layer
        layer = layer + n_layers + 1 if layer < 0 else layer
        if not 1 <= layer <= n_layers:
            raise ValueError(
                f"select_layer={select_layer} is out of range for {name} ({n_layers} decoder layers)"
            )
        self.select_layer = layer
        self.truncated = truncate
        if truncate:
            lm = self.model.language_model
            lm.layers = nn.ModuleList(list(lm.layers)[:layer])
            lm.norm = nn.Identity()  # hidden states of `select_layer` are taken before the final norm
        self.hidden_size = int(self.model.config.text_config.hidden_size)
        self._prefix_len = len(self.processor.tokenizer(PROMPT_PREFIX)["input_ids"])
        self.freeze()

    def code_built_processor(self):
        return None if self.pretrained_source else self.processor

    def identity(self) -> dict:
        return {
            "family": self.family,
            "id": self.name,
            "revision": self.revision,
            "select_layer": self.select_layer,
            "dtype": self.dtype_name,
            "image_size": self.image_size,
        }

    def prompts(self, text: list[str], n_cameras: int) -> list[str]:
        return [f"{PROMPT_PREFIX}{VIDEO_SLOT * n_cameras}{t}<|im_end|>\n" for t in text]

    def encode(self, frames: Tensor, text: list[str]) -> tuple[Tensor, Tensor]:
        b, t, v = frames.shape[:3]
        videos = [frames[i, :, j].float().cpu() for i in range(b) for j in range(v)]
        px = self.image_size * self.image_size
        inputs = self.processor(
            text=self.prompts(text, v),
            videos=videos,
            padding=True,
            return_tensors="pt",
            videos_kwargs=dict(do_rescale=False, size={"shortest_edge": px, "longest_edge": px}),
        ).to(frames.device)
        param = next(self.model.parameters())
        out = self.model(
            input_ids=inputs["input_ids"],
            attention_mask=inputs["attention_mask"],
            pixel_values_videos=inputs["pixel_values_videos"].to(param.dtype),
            video_grid_thw=inputs["video_grid_thw"],
            second_per_grid_ts=inputs.get("second_per_grid_ts"),
            use_cache=False,
            output_hidden_states=not self.truncated,
        )
        hidden = out.last_hidden_state if self.truncated else out.hidden_states[self.select_layer]
        mask = inputs["attention_mask"].bool()
        mask[:, : self._prefix_len] = False
        return hidden, mask

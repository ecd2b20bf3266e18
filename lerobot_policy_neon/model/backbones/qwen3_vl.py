"""Qwen3-VL (Cosmos-Reason2-2B/8B) as a frozen video backbone.

Clips go in as videos with their real frame timestamps (`<t seconds>` text before each temporal
patch, from `fps`); DeepStack injects vision features into the first decoder layers, so
`select_layer` must lie above them. Hidden size and depth are read from the checkpoint config.
"""

from __future__ import annotations

from torch import Tensor
from transformers import (
    Qwen2VLImageProcessor,
    Qwen3VLConfig,
    Qwen3VLForConditionalGeneration,
    Qwen3VLProcessor,
)
from transformers.models.qwen3_vl.video_processing_qwen3_vl import Qwen3VLVideoProcessor
from transformers.video_utils import VideoMetadata

from .hf_base import HFVideoBackbone
from .qwen2_5_vl import SPECIAL, VIDEO_SLOT, tiny_qwen_vision_config, tiny_text_config
from .tiny_tokenizer import build_char_tokenizer


class Qwen3VideoBackbone(HFVideoBackbone):
    family = "qwen3_vl"
    tiny_id = "tiny:qwen3_vl"
    model_class = Qwen3VLForConditionalGeneration

    @property
    def min_select_layer(self) -> int:  # above the DeepStack injection layers
        return len(self.model.config.vision_config.deepstack_visual_indexes) + 1

    @staticmethod
    def tiny_processor():
        tok = build_char_tokenizer(SPECIAL, pad_token="<|endoftext|>", unk_token="<unk>")
        kw = dict(patch_size=16, temporal_patch_size=2, merge_size=2)
        return Qwen3VLProcessor(
            image_processor=Qwen2VLImageProcessor(**kw),
            tokenizer=tok,
            video_processor=Qwen3VLVideoProcessor(**kw),
        )

    @staticmethod
    def tiny_config(processor):
        tok = processor.tokenizer
        ids = {t: tok.convert_tokens_to_ids(t) for t in SPECIAL}
        rope = {
            "rope_type": "default",
            "rope_theta": 5e5,
            "mrope_section": [2, 3, 3],
            "mrope_interleaved": True,
        }
        return Qwen3VLConfig(
            text_config=tiny_text_config(tok, head_dim=16, rope_parameters=rope),
            vision_config=tiny_qwen_vision_config(
                16, num_position_embeddings=64, deepstack_visual_indexes=[0]
            ),
            image_token_id=ids["<|image_pad|>"],
            video_token_id=ids["<|video_pad|>"],
            vision_start_token_id=ids["<|vision_start|>"],
            vision_end_token_id=ids["<|vision_end|>"],
        )

    def video_kwargs(self, n_frames: int = 1) -> dict:
        """Qwen3-VL's pixel budget counts every frame of the clip (t x h x w)."""
        px = self.image_size * self.image_size * n_frames
        return dict(do_rescale=False, size={"shortest_edge": px, "longest_edge": px})

    def model_inputs(self, frames: Tensor, text: list[str], audio: Tensor | None) -> dict:
        t, v = frames.shape[1], frames.shape[2]
        meta = [VideoMetadata(total_num_frames=t, fps=self.fps, frames_indices=list(range(t)))] * (
            frames.shape[0] * v
        )
        prompts = [f"{self.prompt_prefix}{VIDEO_SLOT * v}{x}<|im_end|>\n" for x in text]
        return dict(
            self.processor(
                text=prompts,
                videos=self.clips(frames),
                padding=True,
                return_tensors="pt",
                videos_kwargs={**self.video_kwargs(t), "do_sample_frames": False, "video_metadata": meta},
            )
        )

"""SmolVLM2 (256M/500M/2.2B Video-Instruct) as a frozen video backbone.

Frames go in as the model's image list, the way its video prompt lays them out: each frame encoded
by the SigLIP tower and pixel-shuffled into `image_seq_len` tokens, introduced by "Frame from <t>s"
(t from `fps`, sub-second, which the processor's own mm:ss video stamps cannot express), in time
order per camera, so the language model sees the clip's time course. Frames are resized to the
vision tower's own input size (512 px for SmolVLM2), not `image_size`.
"""

from __future__ import annotations

from torch import Tensor
from transformers import (
    SmolVLMConfig,
    SmolVLMForConditionalGeneration,
    SmolVLMImageProcessor,
    SmolVLMProcessor,
)
from transformers.models.smolvlm.video_processing_smolvlm import SmolVLMVideoProcessor

from .hf_base import HFVideoBackbone
from .qwen2_5_vl import tiny_text_config
from .tiny_tokenizer import build_char_tokenizer

SPECIAL = [
    "<|endoftext|>",
    "<unk>",
    "<|im_start|>",
    "<end_of_utterance>",
    "<fake_token_around_image>",
    "<image>",
    "<global-img>",
    "<video>",
]
TINY_FRAME = 64  # the twin's SigLIP input size: (64 / 16)^2 patches / 2^2 = 4 tokens per frame


class SmolVLMBackbone(HFVideoBackbone):
    family = "smolvlm"
    tiny_id = "tiny:smolvlm"
    model_class = SmolVLMForConditionalGeneration
    prompt_prefix = "<|im_start|>User:"
    answer_prefix = "Assistant:"

    def text_model(self):
        return self.model.text_model

    @staticmethod
    def tiny_processor():
        named = {  # the attributes the real SmolVLM2 tokenizer exposes (SmolVLA reads the *_id of two)
            "fake_image_token": "<fake_token_around_image>",
            "image_token": "<image>",
            "global_image_token": "<global-img>",
            "end_of_utterance_token": "<end_of_utterance>",
        }
        tok = build_char_tokenizer(SPECIAL, pad_token="<|endoftext|>", unk_token="<unk>", named=named)
        size = {"longest_edge": TINY_FRAME}
        kw = dict(size=size, max_image_size=size, do_image_splitting=False)
        return SmolVLMProcessor(
            image_processor=SmolVLMImageProcessor(**kw),
            tokenizer=tok,
            video_processor=SmolVLMVideoProcessor(**kw),
            image_seq_len=4,
        )

    @staticmethod
    def tiny_config(processor):
        tok = processor.tokenizer
        text = tiny_text_config(
            tok, model_type="llama"
        )  # the same 4-layer, 64-wide decoder as the Qwen twins
        vision = dict(
            hidden_size=32,
            intermediate_size=64,
            num_hidden_layers=2,
            num_attention_heads=2,
            image_size=TINY_FRAME,
            patch_size=16,
        )
        return SmolVLMConfig(
            text_config=text,
            vision_config=vision,
            scale_factor=2,
            image_token_id=tok.convert_tokens_to_ids("<image>"),
            pad_token_id=tok.pad_token_id,
        )

    def vision_tokens(self, inputs: dict, b: int, v: int) -> list[Tensor]:
        out = self.model.get_image_features(inputs["pixel_values"], inputs.get("pixel_attention_mask"))
        per_image = out.pooler_output  # (B * V * T, image_seq_len, hidden), sample-major
        return [x.reshape(-1, x.shape[-1]) for x in per_image.reshape(b, -1, *per_image.shape[-2:])]

    def model_inputs(self, frames: Tensor, text: list[str], audio: Tensor | None) -> dict:
        b, t, v = frames.shape[:3]
        images = [[frames[i, k, j].float().cpu() for j in range(v) for k in range(t)] for i in range(b)]
        slots = "".join(f"Camera {j + 1}:" + "".join(self._frame_slot(k) for k in range(t)) for j in range(v))
        prompts = [f"{self.prompt_prefix}{slots}\n{x}<end_of_utterance>\n" for x in text]
        size = {"longest_edge": int(self.model.config.vision_config.image_size)}  # the tower's input
        return dict(
            self.processor(
                text=prompts,
                images=images,
                padding=True,
                return_tensors="pt",
                images_kwargs=dict(
                    do_rescale=False, do_image_splitting=False, size=size, max_image_size=size
                ),
            )
        )

    def _frame_slot(self, k: int) -> str:
        """The video prompt the processor writes for a frame, with sub-second times (t = k / fps)."""
        return f"\nFrame from {k / self.fps:.1f}s:<image>"

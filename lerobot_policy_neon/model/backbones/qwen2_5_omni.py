"""Qwen2.5-Omni (3B/7B) as a frozen video + audio backbone; it can also speak.

The backbone is the thinker (vision tower, audio tower, language model). The talker and the
token-to-wave decoder are loaded only with `speech=True` (the whole `Qwen2_5OmniForConditionalGeneration`
then, whose thinker the backbone runs; model/narration.py speaks with the rest). Each camera's clip goes in as a video timed by `fps`. With audio (16 kHz mono,
one window per sample) the waveform goes through Omni's own Whisper-style feature extractor and
audio tower and is interleaved with the video in time (`use_audio_in_video`, TMRoPE), the way the
model was trained on audio-visual clips.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from transformers import (
    Qwen2_5OmniConfig,
    Qwen2_5OmniForConditionalGeneration,
    Qwen2_5OmniProcessor,
    Qwen2_5OmniThinkerConfig,
    Qwen2_5OmniThinkerForConditionalGeneration,
    Qwen2VLImageProcessor,
    Qwen2VLVideoProcessor,
    WhisperFeatureExtractor,
)

from .hf_base import HFVideoBackbone
from .qwen2_5_vl import tiny_qwen_vision_config, tiny_text_config
from .tiny_tokenizer import build_char_tokenizer

NAMED = {
    "audio_token": "<|AUDIO|>",
    "audio_bos_token": "<|audio_bos|>",
    "audio_eos_token": "<|audio_eos|>",
    "image_token": "<|IMAGE|>",
    "video_token": "<|VIDEO|>",
    "vision_bos_token": "<|vision_bos|>",
    "vision_eos_token": "<|vision_eos|>",
}
SPECIAL = ["<|endoftext|>", "<unk>", "<|im_start|>", "<|im_end|>", *NAMED.values()]
VIDEO_SLOT = "<|vision_bos|><|VIDEO|><|vision_eos|>"
SAMPLE_RATE = 16_000


class QwenOmniBackbone(HFVideoBackbone):
    family = "qwen2_5_omni"
    tiny_id = "tiny:qwen2_5_omni"
    model_class = Qwen2_5OmniThinkerForConditionalGeneration
    speech_class = Qwen2_5OmniForConditionalGeneration

    def core(self, full: nn.Module) -> nn.Module:
        thinker = getattr(full, "thinker", full)  # the whole model when it speaks
        thinker.lm_head = nn.Identity()  # the thinker's "logits" are then the selected hidden states
        return thinker

    def text_model(self) -> nn.Module:
        return self.model.model

    @staticmethod
    def tiny_processor():
        tok = build_char_tokenizer(SPECIAL, pad_token="<|endoftext|>", unk_token="<unk>", named=NAMED)
        kw = dict(patch_size=14, temporal_patch_size=2, merge_size=2)
        return Qwen2_5OmniProcessor(
            image_processor=Qwen2VLImageProcessor(**kw),
            video_processor=Qwen2VLVideoProcessor(**kw),
            feature_extractor=WhisperFeatureExtractor(
                feature_size=32, sampling_rate=SAMPLE_RATE, chunk_length=2
            ),
            tokenizer=tok,
        )

    @staticmethod
    def tiny_config(processor):
        tok = processor.tokenizer
        ids = {t: tok.convert_tokens_to_ids(t) for t in SPECIAL}
        audio = dict(
            num_mel_bins=32,
            encoder_layers=2,
            encoder_attention_heads=2,
            encoder_ffn_dim=64,
            d_model=32,
            output_dim=64,
            n_window=50,
        )
        rope = {"rope_type": "default", "rope_theta": 1e6, "mrope_section": [2, 2, 4]}
        return Qwen2_5OmniThinkerConfig(
            audio_config=audio,
            vision_config=tiny_qwen_vision_config(window_size=56, fullatt_block_indexes=[1]),
            text_config=tiny_text_config(tok, rope_parameters=rope),
            audio_token_index=ids["<|AUDIO|>"],
            image_token_index=ids["<|IMAGE|>"],
            video_token_index=ids["<|VIDEO|>"],
            audio_start_token_id=ids["<|audio_bos|>"],
            audio_end_token_id=ids["<|audio_eos|>"],
            vision_start_token_id=ids["<|vision_bos|>"],
            vision_end_token_id=ids["<|vision_eos|>"],
        )

    @staticmethod
    def tiny_speech_config(thinker: Qwen2_5OmniThinkerConfig) -> Qwen2_5OmniConfig:
        """The tiny thinker with a 2-layer talker (64 codec tokens) and a small DiT + BigVGAN whose
        upsampling is the real one (240 samples per mel frame, 2 mel frames per codec token)."""
        text_ids = dict(
            tts_text_start_token_id=thinker.vision_start_token_id,  # any ids of the thinker's vocab
            tts_text_end_token_id=thinker.vision_end_token_id,
            tts_text_pad_token_id=thinker.text_config.pad_token_id,
        )
        media = {
            k: getattr(thinker, k)
            for k in (
                "audio_token_index",
                "image_token_index",
                "video_token_index",
                "vision_start_token_id",
                "vision_end_token_id",
                "audio_start_token_id",
                "audio_end_token_id",
            )
        }
        talker = dict(
            vocab_size=64,
            tts_codec_start_token_id=60,
            tts_codec_end_token_id=61,
            tts_codec_pad_token_id=62,
            tts_codec_mask_token_id=63,
            embedding_size=thinker.text_config.hidden_size,
            hidden_size=32,
            intermediate_size=64,
            num_hidden_layers=2,
            num_attention_heads=2,
            num_key_value_heads=1,
            head_dim=16,
            max_position_embeddings=4096,
            rope_parameters={"rope_type": "default", "rope_theta": 1e6, "mrope_section": [2, 2, 4]},
            **text_ids,
            **media,
        )
        dit = dict(
            hidden_size=32,
            num_hidden_layers=2,
            num_attention_heads=2,
            head_dim=16,
            emb_dim=16,
            num_embeds=64,
            mel_dim=8,
            enc_emb_dim=8,
            enc_dim=16,
            enc_channels=[16, 16, 16, 16, 48],
            enc_attention_channels=8,
            enc_se_channels=8,
            look_ahead_layers=[1],
            look_backward_layers=[0],
        )
        vocoder = dict(
            mel_dim=8,
            upsample_initial_channel=64,
            resblock_kernel_sizes=[3],
            resblock_dilation_sizes=[[1, 3, 5]],
        )
        return Qwen2_5OmniConfig(
            thinker_config=thinker.to_dict(),
            talker_config=talker,
            token2wav_config=dict(dit_config=dit, bigvgan_config=vocoder),
            enable_audio_output=True,
        )

    @staticmethod
    def tiny_speakers(config: Qwen2_5OmniConfig) -> dict:
        """One random voice (the real checkpoints ship theirs in spk_dict.pt)."""
        dit = config.token2wav_config.dit_config
        return {
            "tiny": {
                "bos_token": config.thinker_config.vision_start_token_id,
                "cond": torch.randn(1, dit.enc_emb_dim),
                "ref_mel": torch.randn(1, 30, dit.mel_dim),
            }
        }

    def model_inputs(self, frames: Tensor, text: list[str], audio: Tensor | None) -> dict:
        b, v = frames.shape[0], frames.shape[2]
        prompts = [f"{self.prompt_prefix}{VIDEO_SLOT * v}{x}<|im_end|>\n" for x in text]
        kw = {}
        if audio is not None:  # the same window accompanies every camera's clip
            kw["audio"] = [audio[i].float().cpu().numpy() for i in range(b) for _ in range(v)]
            kw["audio_kwargs"] = {"sampling_rate": SAMPLE_RATE}
        inputs = self.processor(
            text=prompts,
            videos=self.clips(frames),
            padding=True,
            return_tensors="pt",
            videos_kwargs={**self.video_kwargs(), "fps": self.fps, "use_audio_in_video": audio is not None},
            **kw,
        )
        inputs = dict(inputs)
        inputs["use_audio_in_video"] = audio is not None
        return inputs

    def run(self, inputs: dict, output_hidden_states: bool):
        return self.model(**inputs, use_cache=False, output_hidden_states=output_hidden_states)

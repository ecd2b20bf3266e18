"""Frozen Whisper encoder for families without native audio: a 16 kHz mono window -> tokens.

Whisper's encoder always reads a full 30 s log-mel window (its feature extractor pads to it); only
the positions covering the real samples are kept, then mean-pooled to one token (`pooled`) or
adaptively pooled to `n_tokens` tokens in time order (`tokens`).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from transformers import WhisperConfig, WhisperFeatureExtractor, WhisperModel

SAMPLE_RATE = 16_000
TINY_ID = "tiny:whisper"
OUTPUTS = ("pooled", "tokens")


class WhisperAudioEncoder(nn.Module):
    def __init__(self, name: str = "openai/whisper-tiny", output: str = "pooled", n_tokens: int = 8):
        super().__init__()
        if output not in OUTPUTS:
            raise ValueError(f"audio_output={output!r}; expected one of {list(OUTPUTS)}")
        self.name, self.output, self.n_tokens = name, output, n_tokens
        if name == TINY_ID:
            # 2 s windows, 2 layers, 32 wide: built in code, no download
            self.features = WhisperFeatureExtractor(
                feature_size=80, sampling_rate=SAMPLE_RATE, chunk_length=2
            )
            cfg = WhisperConfig(
                num_mel_bins=80,
                d_model=32,
                encoder_layers=2,
                encoder_attention_heads=2,
                encoder_ffn_dim=64,
                decoder_layers=1,
                decoder_attention_heads=2,
                decoder_ffn_dim=64,
                max_source_positions=100,
            )
            with torch.random.fork_rng():
                torch.manual_seed(0)
                self.encoder = WhisperModel(cfg).encoder
            self.pretrained_source = False
        else:
            self.features = WhisperFeatureExtractor.from_pretrained(name)
            self.encoder = WhisperModel.from_pretrained(name).encoder  # the text decoder is dropped
            self.pretrained_source = True
        self.hidden_size = int(self.encoder.config.d_model)
        for p in self.parameters():
            p.requires_grad_(False)
        self.encoder.eval()

    def train(self, mode: bool = True) -> WhisperAudioEncoder:
        return super().train(False)  # frozen: always in eval mode

    @property
    def n_out(self) -> int:
        return 1 if self.output == "pooled" else self.n_tokens

    @torch.no_grad()
    def forward(self, audio: Tensor) -> Tensor:
        """audio (B, samples) at 16 kHz -> (B, n_out, hidden_size)."""
        samples = audio.shape[-1]
        limit = self.features.n_samples
        if samples > limit:
            raise ValueError(
                f"observation.audio has {samples} samples; {self.name} reads at most {limit} "
                f"({limit / SAMPLE_RATE:.0f} s at {SAMPLE_RATE} Hz)"
            )
        mel = self.features(
            [a.float().cpu().numpy() for a in audio], sampling_rate=SAMPLE_RATE, return_tensors="pt"
        ).input_features
        param = next(self.encoder.parameters())
        hidden = self.encoder(mel.to(param.device, param.dtype)).last_hidden_state.float()
        # encoder positions covering real samples: hop 160 samples per mel frame, stride 2 in the conv stem
        real = max(1, -(-samples // (self.features.hop_length * 2)))
        hidden = hidden[:, :real]
        if self.output == "pooled":
            return hidden.mean(1, keepdim=True)
        return nn.functional.adaptive_avg_pool1d(hidden.transpose(1, 2), self.n_tokens).transpose(1, 2)

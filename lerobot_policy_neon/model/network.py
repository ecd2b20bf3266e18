"""NeonNetwork: Neon's networks as one module, as LeRobot's ACT keeps its `ACT` beside `ACTPolicy`.

The frozen backbone (built on first use when a feature cache stands in for it), the token
projection, language fusion (CNN family: the words condition the image tokens), the proprio,
audio and extra-modality encoders, and the action head. `NeonPolicy` (modeling_neon.py) parses
LeRobot batches, keeps the frame window and action queue, and handles checkpoints around it.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import Tensor, nn

from ..configuration_neon import NeonConfig
from .audio_encoder import WhisperAudioEncoder
from .backbones import build_backbone, detect_family, has_pretrained_source
from .backbones.cnn_layout import frame_columns, position_bias, project_window, project_words
from .flow import FlowHead
from .frame_memo import FrameFeatureMemo, frame_key
from .fusion import LanguageFusion
from .golf import GolfHead
from .layers import MLPEncoder
from .modalities import ModalityTokens
from .streamed_keys import KeyValueMemory, StreamedKeys, WordsPart, words_part

SAVED_PROCESSOR_DIR = "backbone_processor"  # a tokenizer/processor built in code, saved with the checkpoint


def family(config: NeonConfig) -> str:
    return config.backbone_family or detect_family(config.backbone, config.backbone_revision)


def saved_processor_dir(config: NeonConfig) -> str | None:
    path = Path(config.pretrained_path) / SAVED_PROCESSOR_DIR if config.pretrained_path else None
    return str(path) if path is not None and path.is_dir() else None


class NeonNetwork(nn.Module):
    def __init__(self, config: NeonConfig, state_dim: int, cached_hidden: int | None = None):
        """`cached_hidden`: the width of cached backbone tokens, when a feature cache stands in for a
        backbone rebuildable from its public source (it is then built only when live frames arrive)."""
        super().__init__()
        self.config = config
        if cached_hidden is None:
            self.backbone = build_backbone(config, saved_processor_dir(config))
            hidden = self.backbone.hidden_size
        else:
            hidden = cached_hidden
        d = config.hidden_dim
        self.token_proj = nn.Sequential(nn.Linear(hidden, d), nn.RMSNorm(d))
        # families with their own instruction encoder: image tokens are conditioned on the words here
        self.separates_text = family(config) == "torchvision"
        if self.separates_text:
            self.fusion = LanguageFusion(config.language_fusion, d, config.n_heads)
        self.proprio = MLPEncoder(state_dim, d)
        self.native_audio = config.use_audio and family(config) == "qwen2_5_omni"
        if config.use_audio and not self.native_audio:
            self.audio_encoder = WhisperAudioEncoder(
                config.audio_encoder, config.audio_output, config.audio_tokens
            )
            self.audio_proj = nn.Sequential(nn.Linear(self.audio_encoder.hidden_size, d), nn.RMSNorm(d))
            # stands in for the audio tokens when a request carries no audio: fusion width never changes
            self.audio_absent = nn.Parameter(torch.zeros(self.audio_encoder.n_out, d))
        self.modalities = ModalityTokens(config, d)
        self.head = build_head(config)
        if config.compile_head:  # an instance attribute: the state dict and checkpoints stay the same
            name = "velocity" if config.head_type == "flow" else "forward"
            setattr(self.head, name, torch.compile(getattr(self.head, name), dynamic=False))
        self._text_cache: dict[tuple[str, ...], tuple[Tensor, Tensor]] = {}
        self.frame_memo = FrameFeatureMemo()
        # streamed calls hand the golf head its keys and values, computed frame by frame
        # (model/streamed_keys.py); an instance attribute, so a benchmark can time the old path
        self.keys_ahead = self.separates_text and isinstance(self.head, GolfHead) and self.fusion.affine
        self.streamed_keys = StreamedKeys()

    @property
    def device(self) -> torch.device:
        return self.token_proj[0].weight.device

    @property
    def streams_frames(self) -> bool:
        """True when live frames can be encoded one at a time and their features kept (the CNN
        family encodes each frame on its own). The video language models see the window as one
        clip, whose tokens mix frames (temporal patches of 2 frames in Qwen2.5-VL, attention over
        all of them), so there a new frame changes every token: they re-encode the window."""
        return self.separates_text

    def _ensure_backbone(self) -> None:
        if "backbone" not in self._modules:  # trained from a cache: build the backbone for live frames
            self.backbone = build_backbone(self.config, saved_processor_dir(self.config))
            self.backbone.to(self.device)

    def train(self, mode: bool = True) -> NeonNetwork:
        self.frame_memo.clear()  # features are kept for inference only; weights may change in training
        self.streamed_keys.clear()
        return super().train(mode)

    @torch.no_grad()
    def _text_states(self, text: list[str]) -> tuple[Tensor, Tensor]:
        key = tuple(text)
        cached = self._text_cache.get(key)
        if cached is None:
            if len(self._text_cache) >= 64:
                self._text_cache.clear()
            cached = self._text_cache[key] = self.instruction_states(*self.backbone.embed_text(text))
        return cached

    def instruction_states(self, states: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
        """CNN family: word-piece states (B, L, C_text) and mask, from the encoder or the cache, with
        the sentence vector appended as token L when `config.sentence_token` (model/fusion.py)."""
        if not (self.config.sentence_token and self.config.text_tokens):
            return states, mask
        m = mask[..., None].to(states.dtype)
        sentence = torch.nn.functional.normalize((states * m).sum(1) / m.sum(1).clamp_min(1.0), dim=-1)
        return torch.cat([states, sentence[:, None]], 1), torch.cat([mask, mask.new_ones(len(mask), 1)], 1)

    def from_backbone_parts(
        self, parts: tuple[Tensor, Tensor], state: Tensor, audio: Tensor | None, batch: dict
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Video language models: backbone (or cached) tokens and mask, words and pixels already
        fused -> the head's memory, mask and conditioning."""
        tokens, mask = parts
        memory = self.token_proj(tokens.to(self.device).float())
        return self._with_the_rest(memory, mask.to(self.device), None, state, audio, batch)

    def window_tokens(self, feats: Tensor) -> Tensor:
        """CNN family: per-frame features of a window (B, T, V, n, C_img), cached or just encoded ->
        its projected image tokens (B, T*V*n, d)."""
        feats = feats.to(self.device).float()
        return project_window(frame_columns(feats, self.token_proj[0]), self.token_proj, feats.shape[-1])

    def with_words(
        self, img: Tensor, states: Tensor, txt_mask: Tensor, state: Tensor, audio: Tensor | None, batch: dict
    ) -> tuple[Tensor, Tensor, Tensor]:
        """CNN family: projected image tokens + instruction states (B, L, C_text) and their mask ->
        the head's memory, mask and conditioning. The words enter only here, so one `window_tokens`
        serves several instructions (the contrast's wrong ones)."""
        txt = project_words(states.to(self.device).float(), self.token_proj)
        img_mask = torch.ones(img.shape[:2], dtype=torch.bool, device=img.device)
        txt_mask = txt_mask.to(self.device)
        if self.training and self.config.hide_words_prob > 0:  # the sentence token (last) stays
            hidden = torch.rand(len(txt_mask), device=self.device) < self.config.hide_words_prob
            txt_mask = txt_mask.clone()
            txt_mask[hidden, :-1] = False
        img, words = self.fusion(img, txt, txt_mask)  # language fusion, model/fusion.py
        memory, mask = torch.cat([img, txt], dim=1), torch.cat([img_mask, txt_mask], dim=1)
        return self._with_the_rest(memory, mask, words, state, audio, batch)

    def _with_the_rest(
        self,
        memory: Tensor,
        mask: Tensor,
        words: Tensor | None,
        state: Tensor,
        audio: Tensor | None,
        batch: dict,
    ) -> tuple[Tensor, Tensor, Tensor]:
        memory, mask = self.add_audio(memory, mask, audio)
        memory, mask = self.add_modalities(memory, mask, batch)
        return memory, mask, self.cond(state, words)

    def from_frames(
        self, frames: Tensor, state: Tensor, text: list[str], audio: Tensor | None, batch: dict
    ) -> tuple[Tensor, Tensor, Tensor]:
        """(B, T, V, C, H, W) frames and the instructions through the backbone, then as above. In
        inference, streaming families encode only frames they have not seen (model/frame_memo.py)."""
        self._ensure_backbone()
        if self.streams_frames and not self.training:
            return self._streamed(frames, text, state, audio, batch)
        if self.separates_text:
            img = self.window_tokens(self.backbone.window_features(frames))
            return self.with_words(img, *self._text_states(text), state, audio, batch)
        parts = self.backbone(frames, text, audio if self.native_audio else None)
        return self.from_backbone_parts(parts, state, audio, batch)

    def sample(self, memory: Tensor, mask: Tensor, cond: Tensor, **kwargs) -> Tensor:
        seed = self.config.noise_seed
        if seed is not None and kwargs.get("noise") is None:
            kwargs["generator"] = torch.Generator(cond.device).manual_seed(seed)
        return self.head.sample(memory, mask, cond, **kwargs)

    def cond(self, state: Tensor, words: Tensor | None) -> Tensor:
        """The head's conditioning: the proprio token, plus what the words ask for (fusion 'query')."""
        cond = self.proprio(state)
        return cond if words is None else cond + words

    @torch.no_grad()
    def _streamed(self, frames: Tensor, text: list[str], state: Tensor, audio: Tensor | None, batch: dict):
        """`from_frames` where each frame's share of the token projection (its features times the
        image columns of the weight) is kept with it in the frame memo: a frame seen before costs
        neither the backbone nor its part of the projection; nor, with `keys_ahead`, its keys and
        values in the head (`streamed_decoder_inputs`)."""
        linear = self.token_proj[0]
        version = self._weights_version()
        self.frame_memo.keep_for(version)
        keys = [frame_key(f) for f in frames.reshape(-1, *frames.shape[3:])]
        kept = self.frame_memo.features(
            frames,
            lambda f: frame_columns(self.backbone.encode_frames(f).float(), linear),
            keys,
        )
        self.streamed_keys.keep_for(version)
        return self.streamed_decoder_inputs(kept, keys, text, state, audio, batch)

    def streamed_decoder_inputs(
        self, kept: Tensor, keys: list, text: list[str], state: Tensor, audio: Tensor | None, batch: dict
    ) -> tuple[Tensor | KeyValueMemory, Tensor, Tensor]:
        """The head's inputs from the window's per-frame projections `kept` (B, T, V, n, d) and their
        frames' keys. With `keys_ahead`: the keys and values of the image and instruction tokens from
        model/streamed_keys.py (what each instruction alone decides kept with it), the other tokens'
        (audio, modalities) projected as usual; else the memory tokens themselves."""
        if not self.keys_ahead:
            img = project_window(kept, self.token_proj, self.backbone.c_img)
            return self.with_words(img, *self._text_states(text), state, audio, batch)
        b, t, v, n, d = kept.shape
        layers = [attn for attn, _ in self.head.xattn]
        parts = [
            self.streamed_keys.words(s, (t, v, n), lambda s=s: self._words_part(s, (t, v, n), layers))
            for s in text
        ]
        kv, mask, words = self.streamed_keys.keys_values(kept, keys, text, self.token_proj[1], parts)
        extra, extra_mask = self.add_modalities(
            *self.add_audio(kv.new_zeros(b, 0, d), mask[:, :0], audio), batch
        )
        if extra.shape[1]:
            extra_kv = torch.cat([torch.cat(layer.keys_values(extra), -1) for layer in layers], -1)
            kv, mask = torch.cat([kv, extra_kv], 1), torch.cat([mask, extra_mask], 1)
        per_layer = kv.split(d, dim=-1)
        memory = KeyValueMemory([(per_layer[2 * j], per_layer[2 * j + 1]) for j in range(len(layers))])
        return memory, mask, self.cond(state, words)

    def _words_part(self, text: str, layout: tuple[int, int, int], layers: list) -> WordsPart:
        """One instruction's tokens (no padding), their FiLM and keys, for a (T, V, n) window."""
        linear, norm = self.token_proj
        states, txt_mask = self._text_states([text])
        real = txt_mask[0].to(linear.weight.device)
        txt = project_words(states.float(), self.token_proj)[0][real]  # (L, d), no padding
        film = [None if x is None else x[0] for x in self.fusion.from_words(txt[None], real[real][None])]
        return words_part(txt, film, position_bias(*layout, linear, self.backbone.c_img), norm, layers)

    def _weights_version(self) -> int:
        """Changes whenever the backbone or the projection (with `keys_ahead`, also the fusion or the
        head) is written in place (load_state_dict).
        Weights made under torch.inference_mode (a backbone built on the first live frames inside
        lerobot-eval) have no version counter; they cannot be written outside inference mode."""
        params = [*self.backbone.parameters(), *self.token_proj.parameters()]
        params += [*self.fusion.parameters(), *self.head.parameters()] if self.keys_ahead else []
        return sum(p._version for p in params if not p.is_inference())

    def add_modalities(self, memory: Tensor, mask: Tensor, batch: dict) -> tuple[Tensor, Tensor]:
        """Append one token per enabled extra modality (its encoding or its absent embedding)."""
        if not len(self.modalities):
            return memory, mask
        extra = self.modalities(batch, memory.shape[0], memory.device).to(memory.dtype)
        return torch.cat([memory, extra], dim=1), torch.cat([mask, mask.new_ones(extra.shape[:2])], dim=1)

    def add_audio(self, memory: Tensor, mask: Tensor, audio: Tensor | None) -> tuple[Tensor, Tensor]:
        """Append the Whisper audio tokens (or the learned 'absent' tokens) to the backbone tokens."""
        if "audio_encoder" not in self._modules:
            return memory, mask
        b = memory.shape[0]
        if audio is None:
            extra = self.audio_absent[None].expand(b, -1, -1)
        else:
            extra = self.audio_proj(self.audio_encoder(audio).to(memory.device))
        keep = mask.new_ones(b, extra.shape[1])
        return torch.cat([memory, extra], dim=1), torch.cat([mask, keep], dim=1)

    def frozen_pretrained_prefixes(self) -> tuple[str, ...]:
        """State-dict prefixes (within this module) rebuilt from a public source at load time."""
        prefixes = ("backbone.",) if has_pretrained_source(self.config) else ()
        audio = self._modules.get("audio_encoder")
        if audio is not None and audio.pretrained_source:
            prefixes += ("audio_encoder.",)
        return prefixes


def build_head(config: NeonConfig) -> nn.Module:
    d = config.hidden_dim
    if config.head_type == "flow":
        return FlowHead(
            d,
            config.chunk_size,
            config.action_dim,
            n_layers=config.flow_layers,
            n_heads=config.n_heads,
            mlp_ratio=config.mlp_ratio,
            dropout=config.dropout,
            num_steps=config.flow_steps,
            time_beta=tuple(config.flow_time_beta),
        )
    return GolfHead(
        d,
        config.chunk_size,
        config.action_dim,
        conditioning=config.conditioning,
        n_blocks=config.n_blocks,
        mlp_ratio=config.mlp_ratio,
        n_heads=config.n_heads,
        n_xattn_layers=config.n_xattn_layers,
        cap=config.softcap,
        dropout=config.dropout,
    )

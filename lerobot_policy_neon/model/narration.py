"""Narration: the frozen VLM says in one sentence what the robot is about to do (and, for
Qwen2.5-Omni, speaks it).

The backbone runs a copy of the checkpoint cut at `select_layer`; a narrating backbone also keeps
the whole generating model it was cut from (`share_weights`: the two module trees hold the same
parameter tensors, so the layers below the cut cost no second copy). Narration is a plain
`generate` of that model on the same frames and instruction with a narration prompt: greedy, at
most `narration_max_tokens`. With speech, Qwen2.5-Omni's own `generate(generation_mode="audio")`
runs the thinker, the talker (codec tokens, sampled as the model's defaults do) and the
token-to-wave decoder (DiT + BigVGAN, 24 kHz). Nothing here touches the decoder or the action path.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

NARRATION_PROMPT = "Instruction: {instruction}\nIn one short sentence, say what you are about to do."
OMNI_SAMPLE_RATE = 24_000  # Qwen2.5-Omni's token-to-wave output rate


@dataclass
class Narration:
    text: str
    tokens: int  # generated text tokens
    audio: np.ndarray | None = None  # mono float32 waveform in [-1, 1]
    sample_rate: int | None = None
    seconds: float = 0.0  # generation time


def share_weights(module: nn.Module) -> nn.Module:
    """A new module tree over the same parameters and buffers: replacing a child in the copy (the
    backbone's truncation does) leaves the original whole, while both read the same tensors."""
    clone = copy.copy(module)
    clone._parameters = dict(module._parameters)
    clone._buffers = dict(module._buffers)
    clone._modules = {k: None if m is None else share_weights(m) for k, m in module._modules.items()}
    return clone


class Narrator:
    """Generates narration with the whole model a backbone was cut from (not a submodule of the
    policy: it is neither saved nor moved with it, and follows the backbone's device when used)."""

    def __init__(
        self, backbone, generator: nn.Module, max_tokens: int, speech_tokens: int, speaker: str | None
    ):
        self.backbone, self.generator = backbone, generator.requires_grad_(False).eval()
        # its own processor: a fast tokenizer used from two threads at once fails ("Already
        # borrowed"), and the control path tokenises on the model thread while this one narrates
        self.prompter = copy.copy(backbone)
        self.prompter.processor = copy.deepcopy(backbone.processor)
        self.max_tokens, self.speech_tokens = max_tokens, speech_tokens
        self.speaks = hasattr(generator, "token2wav")
        self.speaker = speaker
        if self.speaks:
            voices = list(generator.speaker_map)
            if speaker is None:
                self.speaker = "Chelsie" if "Chelsie" in voices else (voices[0] if voices else None)
            if self.speaker not in voices:
                raise ValueError(f"speaker={speaker!r} is not one of this checkpoint's voices {voices}")

    def narrate(
        self, frames: Tensor, instruction: str, audio: Tensor | None = None, speech: bool = False
    ) -> Narration:
        """One sample's narration: frames (1, T, V, C, H, W) in [0, 1], its instruction."""
        if speech and not self.speaks:
            raise ValueError("this policy was loaded without speech: load it with speech=True (Qwen2.5-Omni)")
        t0 = time.perf_counter()
        device = next(self.backbone.parameters()).device
        self.generator.to(device)  # the layers above the cut and the LM head follow the backbone
        with torch.inference_mode():  # (not around the move: weights made there would be inference tensors)
            return self._generate(frames, instruction, audio, speech, device, t0)

    def _generate(self, frames, instruction, audio, speech, device, t0) -> Narration:
        question = NARRATION_PROMPT.format(instruction=instruction)
        inputs = self.prompter.answer_inputs(frames, question, audio, device)
        prompt_len = inputs["input_ids"].shape[1]
        tok = self.prompter.tokenizer
        text_kw = dict(max_new_tokens=self.max_tokens, do_sample=False, pad_token_id=tok.pad_token_id)
        wave = None
        if speech:
            sequences, wave = self.generator.generate(
                **inputs,
                speaker=self.speaker,
                generation_mode="audio",
                talker_max_new_tokens=self.speech_tokens,
                **{f"thinker_{k}": v for k, v in text_kw.items()},
            )
            wave = wave.reshape(-1).float().clamp(-1, 1).cpu().numpy()
        else:
            thinker = self.generator.thinker if self.speaks else self.generator
            sequences = thinker.generate(**inputs, **text_kw)
        new = sequences[0, prompt_len:]
        text = tok.decode(new, skip_special_tokens=True).strip()
        rate = OMNI_SAMPLE_RATE if wave is not None else None
        return Narration(text, len(new), wave, rate, time.perf_counter() - t0)

"""Shared machinery of the transformers video/vision-language backbones.

A family subclass says how to build its tiny twin, which model class loads the checkpoint, where its
language model's decoder layers live and how a frame window + instruction become model inputs.
This class does the rest: loading (dtype, device_map, quantisation, attention implementation),
layer selection with truncation (decoder layers above `select_layer` and the final norm are
removed, so they cost nothing), freezing, and the token mask (padding and the chat prefix out).
"""

from __future__ import annotations

import importlib.util

import torch
from torch import Tensor, nn
from transformers import AutoProcessor

from ..narration import Narrator, share_weights
from .base import Backbone

DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16, "float16": torch.float16}


def loading_kwargs(
    dtype: str, device_map: str | None, quantization: str | None, attn_implementation: str | None
) -> dict:
    """`from_pretrained` keyword arguments for a big checkpoint."""
    kw: dict = {"dtype": DTYPES[dtype]}
    if device_map:
        kw["device_map"] = device_map
    if attn_implementation:
        kw["attn_implementation"] = attn_implementation
    if quantization:
        if importlib.util.find_spec("bitsandbytes") is None:
            raise ImportError(
                f"backbone_quantization={quantization!r} needs bitsandbytes: pip install bitsandbytes "
                "(CUDA GPU required), or set backbone_quantization=None"
            )
        from transformers import BitsAndBytesConfig

        if quantization == "4bit":
            kw["quantization_config"] = BitsAndBytesConfig(
                load_in_4bit=True, bnb_4bit_quant_type="nf4", bnb_4bit_compute_dtype=DTYPES[dtype]
            )
        else:
            kw["quantization_config"] = BitsAndBytesConfig(load_in_8bit=True)
    return kw


class HFVideoBackbone(Backbone):
    family = ""
    tiny_id = ""
    model_class = None  # the transformers class whose from_pretrained loads the checkpoint
    prompt_prefix = "<|im_start|>user\n"  # chat boilerplate before the media: masked out
    answer_prefix = "<|im_start|>assistant\n"  # opens the model's turn when it narrates
    speech_class = None  # the class that also loads a talker and a speech decoder (Omni)
    narrator: Narrator | None = None  # set when the backbone narrates
    default_layer_fraction = 0.5  # select_layer=None -> this fraction of the decoder depth
    min_select_layer = 1

    def __init__(
        self,
        name: str,
        revision: str | None = None,
        select_layer: int | None = None,
        dtype: str = "float32",
        image_size: int = 224,
        fps: float = 10.0,
        *,
        device_map: str | None = None,
        quantization: str | None = None,
        attn_implementation: str | None = None,
        truncate: bool = True,
        saved_processor: str | None = None,
        features: str = "language",
        narration: dict | None = None,
    ):
        """`narration`: keep the whole model to narrate with (model/narration.py): {"speech": bool,
        "max_tokens": int, "speech_tokens": int, "speaker": str | None}."""
        super().__init__()
        speech = bool(narration and narration.get("speech"))
        if speech and self.speech_class is None:
            raise ValueError(
                f"speech=True needs the qwen2_5_omni family (its talker and token-to-wave decoder); "
                f"{name} is {self.family}"
            )
        model_class = self.speech_class if speech else self.model_class
        self.name, self.revision, self.image_size, self.fps = name, revision, image_size, fps
        self.dtype_name = dtype
        if name == self.tiny_id:
            # the copy saved in a checkpoint wins over the one built in code
            self.processor = (
                AutoProcessor.from_pretrained(saved_processor) if saved_processor else self.tiny_processor()
            )
            config = self.tiny_config(self.processor)
            if speech:
                config = self.tiny_speech_config(config)
            full = model_class._from_config(
                config, dtype=DTYPES[dtype], attn_implementation=attn_implementation
            )
            if speech:
                full.speaker_map = self.tiny_speakers(full.config)
            self.pretrained_source = False
        else:
            self.processor = AutoProcessor.from_pretrained(name, revision=revision)
            kw = loading_kwargs(dtype, device_map, quantization, attn_implementation)
            full = model_class.from_pretrained(name, revision=revision, **kw)
            self.pretrained_source = True
        whole = full if narration else None
        if narration:  # the cut below works on a copy of the module tree; `whole` stays whole
            full = share_weights(full)
        self.model = self.core(full)
        self.features = features
        text_model, text_config = self.text_model(), self.text_config()
        n_layers = int(text_config.num_hidden_layers)
        if features == "vision":  # vision tower + instruction embeddings: no decoder layer runs
            select_layer = 0 if select_layer is None else select_layer
            if select_layer != 0:
                raise ValueError("backbone_features='vision' uses no decoder layer: leave select_layer unset")
            text_model.layers, text_model.norm = nn.ModuleList(), nn.Identity()
        layer = round(n_layers * self.default_layer_fraction) if select_layer is None else select_layer
        layer = layer + n_layers + 1 if layer < 0 else layer
        if features != "vision" and not max(1, self.min_select_layer) <= layer <= n_layers:
            raise ValueError(
                f"select_layer={select_layer} is out of range for {name} ({n_layers} decoder layers; "
                f"{self.family} needs >= {self.min_select_layer})"
            )
        self.select_layer, self.truncated = layer, truncate
        if truncate and features != "vision":
            text_model.layers = nn.ModuleList(list(text_model.layers)[:layer])
            text_model.norm = nn.Identity()  # `select_layer` hidden states are taken before the final norm
        self.hidden_size = int(text_config.hidden_size)
        self._prefix_len = len(self.tokenizer(self.prompt_prefix)["input_ids"])
        self.freeze()
        if whole is not None:
            speaker = narration.get("speaker")
            self.narrator = Narrator(
                self, whole, narration["max_tokens"], narration["speech_tokens"], speaker
            )

    # ----------------------------------------------------------------- family hooks
    @staticmethod
    def tiny_processor():
        raise NotImplementedError

    @staticmethod
    def tiny_config(processor):
        raise NotImplementedError

    def core(self, full: nn.Module) -> nn.Module:
        """What is kept of the loaded model (the LM head is never needed)."""
        return full.model

    def text_model(self) -> nn.Module:
        return self.model.language_model

    def text_config(self):
        return self.model.config.text_config

    def model_inputs(self, frames: Tensor, text: list[str], audio: Tensor | None) -> dict:
        raise NotImplementedError

    def vision_tokens(self, inputs: dict, b: int, v: int) -> list[Tensor]:
        """The vision tower's output projected to the language model's width, one (n, hidden) per
        sample (its V clips in order). Qwen families: merged video tokens."""
        out = self.model.get_video_features(inputs["pixel_values_videos"], inputs["video_grid_thw"])
        clips = _split_clips(out.pooler_output, inputs["video_grid_thw"], self.model.config.vision_config)
        return [torch.cat(clips[i * v : (i + 1) * v]) for i in range(b)]

    def run(self, inputs: dict, output_hidden_states: bool):
        return self.model(**inputs, use_cache=False, output_hidden_states=output_hidden_states)

    # ----------------------------------------------------------------- shared
    @property
    def tokenizer(self):
        return self.processor.tokenizer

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
            "fps": self.fps,
            "features": self.features,
        }

    def video_kwargs(self) -> dict:
        px = self.image_size * self.image_size
        return dict(do_rescale=False, size={"shortest_edge": px, "longest_edge": px})

    def clips(self, frames: Tensor) -> list[Tensor]:
        """(B, T, V, C, H, W) -> B*V clips (T, C, H, W), sample-major, on the CPU for the processor."""
        b, _, v = frames.shape[:3]
        return [frames[i, :, j].float().cpu() for i in range(b) for j in range(v)]

    def encode(self, frames: Tensor, text: list[str], audio: Tensor | None = None) -> tuple[Tensor, Tensor]:
        inputs = self.model_inputs(frames, text, None if self.features == "vision" else audio)
        param = next(self.model.parameters())
        inputs = {k: _to(v, frames.device, param.dtype) for k, v in inputs.items()}
        if self.features == "vision":
            return self._vision_encode(inputs, frames.shape[0], frames.shape[2], text, frames.device)
        out = self.run(inputs, output_hidden_states=not self.truncated)
        hidden = _last_hidden(out) if self.truncated else out.hidden_states[self.select_layer]
        return hidden, self._token_mask(inputs["attention_mask"])

    def answer_inputs(self, frames: Tensor, question: str, audio: Tensor | None, device) -> dict:
        """Model inputs that ask `question` about one sample's frames and open the model's answer
        (what `generate` continues), on `device` in the model's dtype."""
        inputs = self.model_inputs(frames, [question], audio)
        answer = self.tokenizer(self.answer_prefix, add_special_tokens=False, return_tensors="pt")[
            "input_ids"
        ]
        rows = [
            k for k, v in inputs.items() if isinstance(v, Tensor) and v.shape == inputs["input_ids"].shape
        ]
        for k in rows:  # ids, attention mask and the token-type rows some processors add (text: 0)
            fill = {"input_ids": answer, "attention_mask": torch.ones_like(answer)}.get(
                k, torch.zeros_like(answer)
            )
            inputs[k] = torch.cat([inputs[k], fill.to(inputs[k].dtype)], dim=1)
        dtype = next(self.model.parameters()).dtype
        return {k: _to(v, device, dtype) for k, v in inputs.items()}

    def _vision_encode(self, inputs: dict, b: int, v: int, text: list[str], device) -> tuple[Tensor, Tensor]:
        """Vision tokens + the instruction's token embeddings (a lookup), padded into one batch."""
        vis = self.vision_tokens(inputs, b, v)
        ids = self.tokenizer(text, padding=True, return_tensors="pt").to(device)
        emb = self.model.get_input_embeddings()(ids["input_ids"])
        rows = [torch.cat([vis[i].to(emb.dtype), emb[i][ids["attention_mask"][i].bool()]]) for i in range(b)]
        n = max(len(r) for r in rows)
        tokens = emb.new_zeros(b, n, emb.shape[-1])
        mask = torch.zeros(b, n, dtype=torch.bool, device=device)
        for i, r in enumerate(rows):
            tokens[i, : len(r)], mask[i, : len(r)] = r, True
        return tokens, mask

    def _token_mask(self, attention_mask: Tensor) -> Tensor:
        """Real tokens minus the chat prefix (left or right padding)."""
        mask = attention_mask.bool().clone()
        start = mask.float().argmax(dim=1)  # first real token of each row
        for row, s in enumerate(start.tolist()):
            mask[row, s : s + self._prefix_len] = False
        return mask


def _split_clips(embeds, grid_thw: Tensor, vision_config) -> list[Tensor]:
    """Merged vision tokens (flat, or split per clip or per temporal slice) -> one tensor per clip."""
    if isinstance(embeds, (list, tuple)):
        embeds = torch.cat(list(embeds))
    sizes = (grid_thw.prod(-1) // vision_config.spatial_merge_size**2).tolist()
    return list(torch.split(embeds, sizes))


def _to(value, device, dtype):
    if not isinstance(value, Tensor):
        return value
    return value.to(device, dtype) if torch.is_floating_point(value) else value.to(device)


def _last_hidden(out) -> Tensor:
    hidden = getattr(out, "last_hidden_state", None)
    return hidden if hidden is not None else out.logits  # causal-LM wrappers whose head was removed

"""The decoder's keys and values of streamed image tokens, computed frame by frame.

In a streamed call (model/frame_memo.py) three of the window's four frames were seen before, yet the
golf head's cross-attention would project every memory token to keys and values again: at the CPU
preset's 128 px, 256 image tokens x 512 -> 1024, two thirds of the decoder's FLOPs. Image token i of
frame f at window place p reaches its key (and value, alike) as

    k = W (FiLM(RMSNorm(x + c))) + b = s * (A x + A c) + (W beta + b),   A = W diag(g * (1 + gamma)),

with x the frame's share of the token projection (kept per frame), c the position columns and bias
at place p, g the norm's weight, s = 1 / rms(x + c) one number per token, and (gamma, beta) the
words' FiLM (model/fusion.py). So A x depends only on the frame and the instruction and is kept per
(instruction, frame); A c and the shift per instruction and window layout; s is computed for every
token. The same sums in another order: equal to projecting the whole memory within float rounding.
For language fusion without cross-attention to the words (`LanguageFusion.affine`).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import NamedTuple

import torch
from torch import Tensor, nn

from .frame_memo import FrameFeatureMemo

FRAME_CAPACITY = 64  # (instruction, frame) pairs: 16 four-frame windows (128 px preset: 256 kB each)
INSTRUCTION_CAPACITY = 16  # (instruction, window layout) pairs: what the words alone decide


class KeyValueMemory(NamedTuple):
    """The decoder memory as each cross-attention layer's (keys, values), (B, N, d) each."""

    layers: list[tuple[Tensor, Tensor]]


class WordsPart(NamedTuple):
    """What one instruction alone decides, for a window layout of N image tokens."""

    a: Tensor  # (2dL, d): every layer's key and value weights times the norm weight and FiLM scale
    a_pos: Tensor  # (N, 2dL): A times the position columns and bias at each place
    a_shift: Tensor  # (2dL,): the key/value weights times the FiLM shift, plus their bias
    txt_kv: Tensor  # (L, 2dL): the instruction tokens' keys and values
    words: Tensor | None  # (d,): the words' addition to the decoder's conditioning
    position_bias: Tensor  # (N, d): the token projection's position columns and bias at each place


def words_part(
    txt: Tensor,
    film: tuple[Tensor | None, Tensor | None, Tensor | None],
    position_bias: Tensor,
    norm: nn.RMSNorm,
    layers: list[nn.Module],
) -> WordsPart:
    """txt (L, d): one instruction's projected tokens (padding left out); film: the words' (gamma,
    beta, cond addition), (d,) each or None, from `LanguageFusion.from_words`; position_bias (N, d);
    layers: the head's CrossAttention blocks."""
    d = txt.shape[-1]
    weight = torch.cat([layer.attn.in_proj_weight[d:] for layer in layers])  # (2dL, d)
    bias = torch.cat([layer.attn.in_proj_bias[d:] for layer in layers])
    gamma, beta, words = film
    a = weight * (norm.weight if gamma is None else norm.weight * (1 + gamma))
    a_shift = bias if beta is None else weight @ beta + bias
    return WordsPart(a, position_bias @ a.T, a_shift, txt @ weight.T + bias, words, position_bias)


class StreamedKeys:
    """A x per (instruction, frame) and the `WordsPart` per (instruction, window layout), both
    forgotten when the weights that made them change (`keep_for`)."""

    def __init__(self, capacity: int = FRAME_CAPACITY):
        self.frames = FrameFeatureMemo(capacity)
        self._words: OrderedDict[tuple, WordsPart] = OrderedDict()

    def clear(self) -> None:
        self.frames.clear()
        self._words.clear()

    def keep_for(self, version) -> None:
        if self.frames.keep_for(version):
            self._words.clear()

    def words(self, text: str, layout: tuple, build: Callable[[], WordsPart]) -> WordsPart:
        key = (text, layout)
        part = self._words.get(key)
        if part is None:
            part = self._words[key] = build()
            while len(self._words) > INSTRUCTION_CAPACITY:
                self._words.popitem(last=False)
        self._words.move_to_end(key)
        return part

    def keys_values(
        self, projected: Tensor, frame_keys: list, texts: list[str], norm: nn.RMSNorm, parts: list[WordsPart]
    ) -> tuple[Tensor, Tensor, Tensor | None]:
        """projected (B, T, V, n, d): each frame's share of the token projection; frame_keys: the
        B*T*V frames' `frame_key`s; texts and parts: each sample's instruction and its `WordsPart`;
        norm: the projection's RMSNorm. Returns the keys and values of every layer over the image
        tokens then the instruction tokens, (B, T*V*n + L, 2dL) layer by layer, keys before values
        (instructions shorter than the longest padded), their mask and the words' conditioning."""
        b, t, v, n, d = projected.shape
        image_tokens, longest = t * v * n, max(p.txt_kv.shape[0] for p in parts)
        z = projected.reshape(b, image_tokens, d) + parts[0].position_bias  # the layout's, whatever the words
        eps = norm.eps if norm.eps is not None else torch.finfo(z.dtype).eps
        inv_rms = torch.rsqrt(z.square_().mean(-1, keepdim=True) + eps)
        out = z.new_zeros(b, image_tokens + longest, parts[0].a.shape[0])
        mask = torch.zeros(b, image_tokens + longest, dtype=torch.bool, device=z.device)
        for i, part in enumerate(parts):
            frames = projected[i].reshape(t * v, n, d)
            keys = [(texts[i], k) for k in frame_keys[i * t * v : (i + 1) * t * v]]
            a_x = self.frames.kept_values(keys, lambda todo, f=frames, a=part.a: f[todo] @ a.T)
            image = out[i, :image_tokens].view(t * v, n, -1)
            for j, frame in enumerate(a_x):  # (A x + A c) * s + shift, the gather fused with the sum
                torch.add(frame, part.a_pos[j * n : (j + 1) * n], out=image[j])
            out[i, :image_tokens].mul_(inv_rms[i]).add_(part.a_shift)
            out[i, image_tokens : image_tokens + part.txt_kv.shape[0]] = part.txt_kv
            mask[i, : image_tokens + part.txt_kv.shape[0]] = True
        words = None if parts[0].words is None else torch.stack([p.words for p in parts])
        return out, mask, words

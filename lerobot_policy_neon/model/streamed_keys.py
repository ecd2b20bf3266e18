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
INSTRUCTION_CAPACITY = 4  # batches of instructions (what depends on the words alone)


class KeyValueMemory(NamedTuple):
    """The decoder memory as each cross-attention layer's (keys, values), (B, N, d) each."""

    layers: list[tuple[Tensor, Tensor]]


class WordsPart(NamedTuple):
    """What a batch's instructions alone decide, for a window layout of N image tokens."""

    a: Tensor  # (B, 2dL, d): every layer's key and value weights times the norm weight and FiLM scale
    a_pos: Tensor  # (B, N, 2dL): A times the position columns and bias at each place
    a_shift: Tensor  # (B, 1, 2dL): the key/value weights times the FiLM shift, plus their bias
    txt_kv: Tensor  # (B, L, 2dL): the instruction tokens' keys and values
    txt_mask: Tensor  # (B, L)
    words: Tensor | None  # the words' addition to the decoder's conditioning (B, d)
    position_bias: Tensor  # (N, d): the token projection's position columns and bias at each place


def words_part(
    txt: Tensor,
    txt_mask: Tensor,
    film: tuple[Tensor | None, Tensor | None, Tensor | None],
    position_bias: Tensor,
    norm: nn.RMSNorm,
    layers: list[nn.Module],
) -> WordsPart:
    """txt (B, L, d) projected instruction tokens and their mask; film: the words' (gamma, beta, cond
    addition) from `LanguageFusion.from_words`; position_bias (N, d); layers: the CrossAttention blocks."""
    d = txt.shape[-1]
    weight = torch.cat([layer.attn.in_proj_weight[d:] for layer in layers])  # (2dL, d)
    bias = torch.cat([layer.attn.in_proj_bias[d:] for layer in layers])
    gamma, beta, words = film
    scale = norm.weight.expand(txt.shape[0], d) if gamma is None else norm.weight * (1 + gamma)
    a = weight * scale[:, None]
    a_shift = bias.expand(txt.shape[0], -1) if beta is None else beta @ weight.T + bias
    a_pos = position_bias @ a.transpose(1, 2)
    return WordsPart(a, a_pos, a_shift[:, None], txt @ weight.T + bias, txt_mask, words, position_bias)


class StreamedKeys:
    """A x per (instruction, frame) and the `WordsPart` per batch of instructions and layout, both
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

    def words(self, texts: list[str], layout: tuple, build: Callable[[], WordsPart]) -> WordsPart:
        key = (tuple(texts), layout)
        part = self._words.get(key)
        if part is None:
            part = self._words[key] = build()
            while len(self._words) > INSTRUCTION_CAPACITY:
                self._words.popitem(last=False)
        self._words.move_to_end(key)
        return part

    def keys_values(
        self, projected: Tensor, frame_keys: list, texts: list[str], norm: nn.RMSNorm, part: WordsPart
    ) -> Tensor:
        """projected (B, T, V, n, d): each frame's share of the token projection; frame_keys: the
        B*T*V frames' `frame_key`s; texts: each sample's instruction; norm: the projection's RMSNorm.
        Returns the keys and values of every layer over the image tokens then the instruction
        tokens: (B, T*V*n + L, 2dL), layer by layer, keys before values."""
        b, t, v, n, d = projected.shape
        z = projected.reshape(b, t * v * n, d) + part.position_bias
        eps = norm.eps if norm.eps is not None else torch.finfo(z.dtype).eps
        inv_rms = torch.rsqrt(z.square_().mean(-1, keepdim=True) + eps)
        out = torch.empty(
            b, t * v * n + part.txt_kv.shape[1], part.a.shape[1], dtype=z.dtype, device=z.device
        )
        for i in range(b):
            frames = projected[i].reshape(t * v, n, d)
            keys = [(texts[i], k) for k in frame_keys[i * t * v : (i + 1) * t * v]]
            a_x = self.frames.kept_values(keys, lambda todo, f=frames, a=part.a[i]: f[todo] @ a.T)
            image = out[i, : t * v * n].view(t * v, n, -1)
            for j, frame in enumerate(a_x):  # (A x + A c) * s + shift, the gather fused with the sum
                torch.add(frame, part.a_pos[i, j * n : (j + 1) * n], out=image[j])
            out[i, : t * v * n].mul_(inv_rms[i]).add_(part.a_shift[i])
        out[:, t * v * n :] = part.txt_kv
        return out

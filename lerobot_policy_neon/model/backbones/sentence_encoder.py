"""Frozen sentence encoder for backbones without a language model (the torchvision CNN family)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from transformers import AutoModel, AutoTokenizer, BertConfig, BertModel
from transformers.utils import logging as hf_logging

from .tiny_tokenizer import build_char_tokenizer

TINY_BERT = "tiny:bert"
MAX_TOKENS = 64


def _tiny_bert() -> tuple[nn.Module, object]:
    tokenizer = build_char_tokenizer(
        ["[PAD]", "[UNK]", "[CLS]", "[SEP]"], pad_token="[PAD]", unk_token="[UNK]"
    )
    cfg = BertConfig(
        vocab_size=len(tokenizer),
        hidden_size=32,
        num_hidden_layers=2,
        num_attention_heads=2,
        intermediate_size=64,
        max_position_embeddings=128,
    )
    return BertModel(cfg), tokenizer


class SentenceEncoder(nn.Module):
    """Mean-pooled, L2-normalised sentence embedding (the sentence-transformers recipe), or the
    per-token states it pools (`token_states`), so a decoder can attend to single words.

    Instructions repeat across a dataset, so both are memoised per string.
    """

    def __init__(self, name: str, revision: str | None = None, saved_tokenizer: str | None = None):
        super().__init__()
        self.name, self.revision = name, revision
        if name == TINY_BERT:
            self.model, self.tokenizer = _tiny_bert()
            if saved_tokenizer:  # the copy saved in a checkpoint wins over the one built in code
                self.tokenizer = AutoTokenizer.from_pretrained(saved_tokenizer)
            self.pretrained_source = False
        else:
            self.tokenizer = AutoTokenizer.from_pretrained(name, revision=revision)
            verbosity = hf_logging.get_verbosity()
            hf_logging.set_verbosity_error()  # sentence-transformers checkpoints carry an unused position_ids
            try:
                self.model = AutoModel.from_pretrained(name, revision=revision)
            finally:
                hf_logging.set_verbosity(verbosity)
            self.pretrained_source = True
        self.hidden_size = int(self.model.config.hidden_size)
        self._memo: dict[str, Tensor] = {}
        self._token_memo: dict[str, Tensor] = {}

    @torch.no_grad()
    def _encode(self, texts: list[str]) -> tuple[Tensor, Tensor]:
        device = next(self.model.parameters()).device
        enc = self.tokenizer(texts, padding=True, truncation=True, max_length=MAX_TOKENS, return_tensors="pt")
        enc = enc.to(device)
        return self.model(**enc).last_hidden_state, enc["attention_mask"].bool()

    def _fill(self, texts: list[str]) -> None:
        new = sorted({t for t in texts if t not in self._memo})
        if not new:
            return
        states, mask = self._encode(new)
        m = mask.unsqueeze(-1).to(states.dtype)
        pooled = F.normalize((states * m).sum(1) / m.sum(1).clamp_min(1.0), dim=-1)
        for i, t in enumerate(new):
            self._memo[t] = pooled[i]
            self._token_memo[t] = states[i, mask[i]]  # its own tokens, [CLS] and [SEP] included

    def forward(self, texts: list[str]) -> Tensor:
        self._fill(texts)
        return torch.stack([self._memo[t] for t in texts])

    def token_states(self, texts: list[str]) -> tuple[Tensor, Tensor]:
        """(B, L, C) per-token states padded to the longest instruction, and the (B, L) mask."""
        self._fill(texts)
        return pad_tokens([self._token_memo[t] for t in texts])

    def _apply(self, fn, recurse=True):
        self._memo.clear()  # device/dtype moves invalidate the memos
        self._token_memo.clear()
        return super()._apply(fn, recurse)


def pad_tokens(rows: list[Tensor]) -> tuple[Tensor, Tensor]:
    """Variable-length (L_i, C) rows -> (B, max L, C) zero-padded, and the (B, max L) mask."""
    n = max(r.shape[0] for r in rows)
    out = rows[0].new_zeros(len(rows), n, rows[0].shape[-1])
    mask = torch.zeros(len(rows), n, dtype=torch.bool, device=rows[0].device)
    for i, r in enumerate(rows):
        out[i, : r.shape[0]], mask[i, : r.shape[0]] = r, True
    return out, mask

"""Frozen sentence encoder for backbones without a language model (the torchvision CNN family)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from transformers import AutoModel, AutoTokenizer, BertConfig, BertModel
from transformers.utils import logging as hf_logging

from .tiny_tokenizer import build_char_tokenizer

TINY_BERT = "tiny:bert"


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
    """Mean-pooled, L2-normalised sentence embedding (the sentence-transformers recipe).

    Instructions repeat across a dataset, so embeddings are memoised per string.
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

    @torch.no_grad()
    def _embed(self, texts: list[str]) -> Tensor:
        device = next(self.model.parameters()).device
        enc = self.tokenizer(texts, padding=True, truncation=True, max_length=64, return_tensors="pt").to(
            device
        )
        out = self.model(**enc).last_hidden_state
        m = enc["attention_mask"].unsqueeze(-1).to(out.dtype)
        return F.normalize((out * m).sum(1) / m.sum(1).clamp_min(1.0), dim=-1)

    def forward(self, texts: list[str]) -> Tensor:
        new = sorted({t for t in texts if t not in self._memo})
        if new:
            for t, e in zip(new, self._embed(new), strict=True):
                self._memo[t] = e
        return torch.stack([self._memo[t] for t in texts])

    def _apply(self, fn, recurse=True):
        self._memo.clear()  # device/dtype moves invalidate the memo
        return super()._apply(fn, recurse)

"""A character-level tokenizer built in code, for the tiny random twins (no download)."""

from __future__ import annotations

import string

from tokenizers import Tokenizer, decoders, models, normalizers, pre_tokenizers
from transformers import PreTrainedTokenizerFast

_CHARS = string.ascii_lowercase + string.digits + string.punctuation


def build_char_tokenizer(
    special_tokens: list[str], pad_token: str, unk_token: str, named: dict[str, str] | None = None
) -> PreTrainedTokenizerFast:
    """WordPiece over single characters: every lowercase word splits into known pieces. `named`
    gives special tokens attribute names a processor reads (e.g. {"image_token": "<|IMAGE|>"})."""
    vocab: dict[str, int] = {}
    for tok in [*special_tokens, *_CHARS, *(f"##{c}" for c in _CHARS)]:
        vocab.setdefault(tok, len(vocab))
    tok = Tokenizer(models.WordPiece(vocab, unk_token=unk_token, max_input_chars_per_word=100))
    tok.normalizer = normalizers.Sequence(
        [normalizers.NFD(), normalizers.Lowercase(), normalizers.StripAccents()]
    )
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [pre_tokenizers.WhitespaceSplit(), pre_tokenizers.Punctuation()]
    )
    tok.decoder = decoders.WordPiece()
    fast = PreTrainedTokenizerFast(
        tokenizer_object=tok, pad_token=pad_token, unk_token=unk_token, extra_special_tokens=named or {}
    )
    fast.add_special_tokens(
        {"additional_special_tokens": [t for t in special_tokens if t not in (pad_token, unk_token)]}
    )
    return fast

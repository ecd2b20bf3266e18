"""Instruction contrast: the loss with another sample's words must exceed the loss with the right ones.

A decoder that fits demonstrations can ignore the instruction on most frames: once a motion is under
way, the frames and the joint state say where the hand goes, and those frames outnumber the few where
only the words decide. Regression alone then rests on a plateau that averages over what the words
could have named. Pairing every sample with a wrong instruction (the batch's next one, skipped when
it is the same meaning: the same string or a phrasing of it) and asking for a margin between the two
losses gives the word pathway a gradient on every frame, without labels beyond the dataset's own
task strings.

`other_meanings` is the stronger pairing (`language_contrast_negatives`): every sample against up to
k other meanings present in its batch, every pair a real difference, the hinges averaged.
When training has told all meanings apart but one pair, that pair then gets a signal on each of
its samples instead of on the third of them whose neighbour happens to be the other one.
"""

from __future__ import annotations

import torch
from torch import Tensor


def meaning(text: str, paraphrases: dict[str, list[str]]) -> str:
    """One name for all phrasings of an instruction's meaning (the first of them in sort order)."""
    return min((text, *paraphrases.get(text, ())))


def wrong_instructions(text: list[str], paraphrases: dict[str, list[str]]) -> tuple[list[str], Tensor]:
    """Each sample's wrong instruction (the next sample's, cyclic) and whether it differs in meaning."""
    wrong = text[1:] + text[:1]
    differs = [meaning(w, paraphrases) != meaning(t, paraphrases) for t, w in zip(text, wrong, strict=True)]
    return wrong, torch.tensor(differs, dtype=torch.bool)


def other_meanings(text: list[str], paraphrases: dict[str, list[str]], k: int) -> list[list[str]]:
    """Up to k rounds of wrong instructions, each differing in meaning from every sample's own.

    The batch's meanings are taken in order of first appearance; in round r a sample gets the r-th
    meaning after its own (cyclic), said as the batch first said it. Fewer rounds when the batch
    holds fewer than k + 1 meanings; none when it holds one."""
    keys = [meaning(t, paraphrases) for t in text]
    said = dict(zip(reversed(keys), reversed(text), strict=True))  # first phrasing of each meaning
    order = list(dict.fromkeys(keys))
    at = [order.index(key) for key in keys]
    return [[said[order[(i + r) % len(order)]] for i in at] for r in range(1, min(k, len(order) - 1) + 1)]


def contrast_hinge(right: Tensor, wrong: Tensor, differs: Tensor, margin: float) -> Tensor:
    """Per sample (B,): max(0, margin - (wrong - right)) where the instructions differ, else 0."""
    return torch.relu(margin - (wrong - right)) * differs.to(right.device, right.dtype)

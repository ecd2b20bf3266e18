"""Instruction contrast: the loss with another sample's words must exceed the loss with the right ones.

A decoder that fits demonstrations can ignore the instruction on most frames: once a motion is under
way, the frames and the joint state say where the hand goes, and those frames outnumber the few where
only the words decide. Regression alone then rests on a plateau that averages over what the words
could have named. Pairing every sample with a wrong instruction (the batch's next one, skipped when
it is the same meaning: the same string or a phrasing of it) and asking for a margin between the two
losses gives the word pathway a gradient on every frame, without labels beyond the dataset's own
task strings.
"""

from __future__ import annotations

import torch
from torch import Tensor


def wrong_instructions(text: list[str], paraphrases: dict[str, list[str]]) -> tuple[list[str], Tensor]:
    """Each sample's wrong instruction (the next sample's, cyclic) and whether it differs in meaning."""
    wrong = text[1:] + text[:1]
    differs = [w != t and w not in paraphrases.get(t, ()) for t, w in zip(text, wrong, strict=True)]
    return wrong, torch.tensor(differs, dtype=torch.bool)


def contrast_hinge(right: Tensor, wrong: Tensor, differs: Tensor, margin: float) -> Tensor:
    """Per sample (B,): max(0, margin - (wrong - right)) where the instructions differ, else 0."""
    return torch.relu(margin - (wrong - right)) * differs.to(right.device, right.dtype)

"""Streaming encoding by content: per-frame features of recently seen frames (for the CNN family, its
backbone features times the token projection's image columns, `NeonNetwork._streamed`), keyed
by a digest of the frame's bytes, so a frame that arrives again in a later window is not encoded again.

Each window of T frames shares T-1 frames with the previous one, whoever sends it: the policy's own
live window (`select_action`), a `neon serve` session, a `NeonClient` that sends its whole window, or
a micro-batch of several callers. Keying by content serves them all with no bookkeeping at the
callers, and nothing stale can be returned: a reset camera, another camera or another size yields
other bytes, hence other keys. For backbones whose features of a frame do not depend on the rest of
the window (the CNN family; see `NeonNetwork.streams_frames`)."""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable

import torch
from torch import Tensor

DEFAULT_CAPACITY = 256  # frames: 64 four-frame windows (the CPU preset at 224 px: 100 kB each, 26 MB)


def frame_key(frame: Tensor) -> tuple:
    """(dtype, shape, SHA-256 of the bytes) of one frame (about 0.3 ms for 224x224 float32 here)."""
    data = frame.detach().contiguous().cpu()
    return data.dtype, tuple(data.shape), hashlib.sha256(data.view(torch.uint8).numpy()).digest()


class FrameFeatureMemo:
    """Least-recently-used features of at most `capacity` frames. `encoded` and `reused` count frames
    (a Prometheus view of them is in serving/metrics.py)."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY):
        self.capacity = capacity
        self._kept: OrderedDict[tuple, Tensor] = OrderedDict()
        self._version = None
        self.encoded = self.reused = 0

    def __len__(self) -> int:
        return len(self._kept)

    def clear(self) -> None:
        self._kept.clear()

    def keep_for(self, version) -> bool:
        """Forget everything when `version` (of the weights that made the features) changed; True then."""
        changed = self._version != version
        if changed:
            self.clear()
            self._version = version
        return changed

    def features(
        self, frames: Tensor, encode: Callable[[Tensor], Tensor], keys: list | None = None
    ) -> Tensor:
        """frames (B, T, V, C, H, W); encode: (N, 1, C, H, W) -> (N, 1, n, c) per-frame features;
        keys: `frame_key` of each frame in that order, when the caller has them.
        Returns (B, T, V, n, c); only frames not kept go through `encode`, in one batch."""
        lead = frames.shape[:3]
        flat = frames.reshape(-1, *frames.shape[3:])
        keys = keys if keys is not None else [frame_key(f) for f in flat]
        out = torch.stack(self.kept_values(keys, lambda todo: encode(flat[todo][:, None])[:, 0]))
        return out.reshape(*lead, *out.shape[1:])

    def kept_values(self, keys: list, compute: Callable[[list[int]], Tensor]) -> list[Tensor]:
        """The kept value of each key; `compute(indices)` gives those of the keys not kept (the first
        occurrence of each, in order), which are kept from then on."""
        have = {k: self._kept[k] for k in keys if k in self._kept}
        todo = {k: i for i, k in enumerate(keys) if k not in have}
        if todo:
            have.update(zip(todo, compute(list(todo.values())), strict=True))
        self.encoded += len(todo)
        self.reused += len(keys) - len(todo)
        for k in keys:  # this call's keys become the most recently used
            self._kept[k] = have[k]
            self._kept.move_to_end(k)
        while len(self._kept) > self.capacity:
            self._kept.popitem(last=False)
        return [have[k] for k in keys]

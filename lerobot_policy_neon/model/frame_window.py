"""The temporal frame window of live observations, as LeRobot's loader builds it for training."""

from __future__ import annotations

from collections import deque

import torch
from torch import Tensor


class FrameWindow:
    """Push one frame per control step; read the last `n_frames` frames every `stride` steps, oldest
    first. At an episode start the first frame is repeated, as LeRobot's loader pads windows."""

    def __init__(self, n_frames: int, stride: int = 1):
        self.stride = stride
        self._frames: deque[Tensor] = deque(maxlen=(n_frames - 1) * stride + 1)

    def reset(self) -> None:
        self._frames.clear()

    def push(self, frame: Tensor) -> Tensor:
        """frame (B, ...) -> window (B, n_frames, ...)."""
        if not self._frames:
            self._frames.extend([frame] * self._frames.maxlen)
        else:
            self._frames.append(frame)
        picked = list(self._frames)[:: -self.stride][::-1]
        return torch.stack(picked, dim=1)

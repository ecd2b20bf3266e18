"""The temporal frame window of live observations, as LeRobot's loader builds it for training.
Imports no torch until `push` stacks tensors: the robot-side client keeps its windows with it."""

from __future__ import annotations

from collections import deque


class FrameWindow:
    """Append one frame per policy step; read the last `n_frames` frames every `stride` steps,
    oldest first. At an episode start the first frame is repeated, as LeRobot's loader pads windows.
    Frames can be anything (tensors for the policy, encoded images for the serving client)."""

    def __init__(self, n_frames: int, stride: int = 1):
        self.stride = stride
        self._frames: deque = deque(maxlen=(n_frames - 1) * stride + 1)

    def reset(self) -> None:
        self._frames.clear()

    def append(self, frame) -> None:
        if not self._frames:
            self._frames.extend([frame] * self._frames.maxlen)
        else:
            self._frames.append(frame)

    def newest(self):
        return self._frames[-1] if self._frames else None

    def picked(self) -> list:
        return list(self._frames)[:: -self.stride][::-1]

    def __len__(self) -> int:
        return len(self._frames)

    def push(self, frame):
        """frame (B, ...) tensor -> window (B, n_frames, ...)."""
        import torch

        self.append(frame)
        return torch.stack(self.picked(), dim=1)

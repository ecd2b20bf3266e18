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

    def picked(self) -> list:
        return list(self._frames)[:: -self.stride][::-1]

    def __len__(self) -> int:
        return len(self._frames)

    def push(self, frame):
        """frame (B, ...) tensor -> window (B, n_frames, ...)."""
        import torch

        self.append(frame)
        return torch.stack(self.picked(), dim=1)


class _Frame:
    __slots__ = ("frame", "features")

    def __init__(self, frame):
        self.frame, self.features = frame, None


class EncodedFrameWindow(FrameWindow):
    """A live frame window that keeps each frame's backbone features (streaming encoding): when a
    window is read, only frames never encoded go through `encode`, once, in one batch. For backbones
    whose features of a frame do not depend on the rest of the window (`per_frame`). A frame of
    another shape than the window's (batch size, cameras, size) starts a new window."""

    def append(self, frame) -> None:
        if self._frames and self._frames[-1].frame.shape != frame.shape:
            self.reset()
        super().append(_Frame(frame))

    def features(self, encode):
        """encode: (N, ...) frames -> (N, ...) features. Returns (B, n_frames, ...) features."""
        import torch

        picked = self.picked()
        todo = list({id(f): f for f in picked if f.features is None}.values())
        if todo:
            feats = encode(torch.cat([f.frame for f in todo]))
            for f, part in zip(todo, feats.split([len(f.frame) for f in todo]), strict=True):
                f.features = part
        return torch.stack([f.features for f in picked], dim=1)

"""Per-caller frame windows for single-frame requests.

A request that sends one frame per camera adds it to its caller's window (named by the request's
`session` field; callers that send none share the anonymous window) and the policy receives the
whole window, exactly as if the caller had sent it. So two robots on one server never interleave
their frame histories, and single-frame requests can be micro-batched like windows.
"""

from __future__ import annotations

from collections import OrderedDict

from ..model.frame_window import FrameWindow
from .wire import WireError

MAX_SESSION_CHARS = 64


def session_id(doc: dict) -> str:
    """The request's `session` field ("" when absent), validated."""
    sid = doc.get("session", "")
    if not isinstance(sid, str) or len(sid) > MAX_SESSION_CHARS:
        raise WireError("session", f"must be a string of at most {MAX_SESSION_CHARS} characters")
    return sid


class SessionWindows:
    """Frame windows keyed by session id; the least recently used is dropped beyond `max_sessions`."""

    def __init__(self, cameras: list[str], n_frames: int, stride: int, max_sessions: int = 64):
        self.cameras, self.n_frames, self.stride = cameras, n_frames, stride
        self.max_sessions = max_sessions
        self._windows: OrderedDict[str, FrameWindow] = OrderedDict()

    def __len__(self) -> int:
        return len(self._windows)

    def complete(self, session: str, obs: dict) -> dict:
        """`obs` with every single camera frame (C, H, W) replaced by its session's window: the list of
        its frames, oldest first (the model thread stacks it). Observations that already carry windows
        pass through and leave the session untouched."""
        if all(isinstance(obs[c], list) for c in self.cameras):
            return obs
        if any(isinstance(obs[c], list) for c in self.cameras):
            raise WireError(self.cameras[0], "send one frame for every camera or a window for every camera")
        window = self._windows.pop(session, None)
        if window is None:
            window = FrameWindow(self.n_frames, self.stride)
        self._windows[session] = window  # most recently used last
        while len(self._windows) > self.max_sessions:
            self._windows.popitem(last=False)
        window.append({c: obs[c] for c in self.cameras})
        picked = window.picked()
        return {**obs, **{c: [f[c] for f in picked] for c in self.cameras}}

    def reset(self, session: str | None = None) -> None:
        """Forget one session's frames, or every session's."""
        if session is None:
            self._windows.clear()
        else:
            self._windows.pop(session, None)

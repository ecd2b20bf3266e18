"""`NeonClient`: the robot side of `neon serve`, for a fixed-rate control loop.

The client keeps the policy's frame window at the policy's frame rate, asks for the next chunk
early on a background thread (when the current chunk has less than `lead_s` left), and serves an
action for any control time by interpolating the chunk on its own clock: step k of a chunk is due
k / policy_fps after the observation it was computed from, so the steps that went stale while the
request was in flight are skipped (latency compensation). When a new chunk arrives while the old
one still runs, the two are blended over `blend_s` seconds: `linear`, `exp` (time constant
blend_s / 3), `step` (switch at once), or `rtc` (the server continues the old chunk's unexecuted
prefix itself, then switch). Network errors never raise into the control loop: `action()` returns
None when it has nothing valid, and the safety layer holds or damps. Narration (a server started with
`--narrate`): `request_narration()` makes the next chunk request ask for it, `narration()` fetches it.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass

import httpx
import msgpack
import numpy as np

from ..model.frame_window import FrameWindow
from .narration import NarrationReply
from .wire import ENCODINGS, MSGPACK, encode_frame

log = logging.getLogger("neon.client")
SCHEDULES = ("linear", "exp", "step", "rtc")


class _WindowFrame:
    """A frame of the client's window and its wire encoding, made once on first send: each frame is
    sent in n_obs_frames requests (the server, in turn, encodes it through the backbone once)."""

    __slots__ = ("image", "doc")

    def __init__(self, image: np.ndarray):
        self.image, self.doc = image, None


@dataclass
class Chunk:
    actions: np.ndarray  # (H, A), physical units
    t0: float  # control-clock time of the observation it answers
    fps: float

    def at(self, t: float) -> np.ndarray | None:
        """Linear interpolation between chunk steps; None past the end."""
        x = (t - self.t0) * self.fps
        if x > len(self.actions) - 1:
            return None
        x = max(x, 0.0)
        i = int(math.floor(x))
        j = min(i + 1, len(self.actions) - 1)
        w = x - i
        return (1 - w) * self.actions[i] + w * self.actions[j]

    def remaining_s(self, t: float) -> float:
        return (len(self.actions) - 1) / self.fps - (t - self.t0)


class NeonClient:
    def __init__(
        self,
        url: str,
        task: str,
        *,
        token: str | None = None,
        schedule: str = "linear",
        blend_s: float = 0.2,
        lead_s: float | None = None,
        timeout_s: float = 1.0,
        encoding: str = "jpeg",
        lockstep: bool = False,
    ):
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule={schedule!r}; expected one of {list(SCHEDULES)}")
        if encoding not in ENCODINGS:
            raise ValueError(f"encoding={encoding!r}; expected one of {list(ENCODINGS)}")
        self.url, self.task, self.schedule, self.blend_s = url.rstrip("/"), task, schedule, blend_s
        self.encoding, self.lockstep = encoding, lockstep
        headers = {"Content-Type": MSGPACK, "Accept": MSGPACK}
        if token:
            headers["Authorization"] = f"Bearer {token}"
        self.http = httpx.Client(timeout=timeout_s, headers=headers)
        self.info = self.http.get(f"{self.url}/health").raise_for_status().json()
        self.policy_fps = float(self.info.get("fps") or 10.0)
        self.names = self.info["action_names"]
        self.lead_s = lead_s if lead_s is not None else 0.5 * self.info["n_action_steps"] / self.policy_fps
        self._windows = {
            c: FrameWindow(self.info["n_obs_frames"], self.info["frame_stride"]) for c in self.info["cameras"]
        }
        self._lock = threading.Lock()
        self._current: Chunk | None = None
        self._previous: Chunk | None = None
        self._switch_t = 0.0
        self._obs: dict | None = None
        self._last_window_t: float | None = None
        self._inflight = False
        self._narration_ask: dict | None = None  # what the next chunk request asks for besides
        self.narration_id: str | None = None  # the latest narration the server started
        self.latencies_s: list[float] = []
        self.errors: list[str] = []

    # ----------------------------------------------------------------- control-loop side
    def reset(self) -> None:
        with self._lock:
            self._current = self._previous = None
            self._obs, self._last_window_t = None, None
            for w in self._windows.values():
                w.reset()
        self._post("/reset", {})

    def observe(self, t: float, frames: dict[str, np.ndarray], state: np.ndarray) -> None:
        """Give the latest observation (uint8 HxWx3 per camera, state in physical units) at time t."""
        with self._lock:
            due = self._last_window_t is None or t - self._last_window_t >= 1.0 / self.policy_fps - 1e-9
            if due:  # the window advances at the policy's frame rate, not the control rate
                self._last_window_t = t
                for cam, frame in frames.items():  # "ego_view" or "observation.images.ego_view"
                    key = cam if cam in self._windows else f"observation.images.{cam}"
                    if key not in self._windows:
                        raise KeyError(f"camera {cam!r} is not one of the policy's {list(self._windows)}")
                    self._windows[key].append(_WindowFrame(frame))
            self._obs = {
                "t": t,
                "state": np.asarray(state, dtype=np.float64).tolist(),
                "frames": {c: w.picked() for c, w in self._windows.items()},
            }
        if self._needs_chunk(t):
            if self.lockstep:
                self._request()
            elif not self._inflight:
                self._inflight = True
                threading.Thread(target=self._request, daemon=True).start()

    def action(self, t: float) -> np.ndarray | None:
        """The action for control time t (None when there is no valid chunk)."""
        with self._lock:
            cur, prev, switch = self._current, self._previous, self._switch_t
        if cur is None:
            return None
        new = cur.at(t)
        old = prev.at(t) if prev is not None else None
        if new is None:
            return old
        if old is None or self.schedule in ("step", "rtc") or self.blend_s <= 0:
            return new
        dt = t - switch
        if self.schedule == "linear":
            alpha = min(1.0, max(0.0, dt / self.blend_s))
        else:
            alpha = 1.0 - math.exp(-3.0 * max(dt, 0.0) / self.blend_s)
        return alpha * new + (1 - alpha) * old

    def request_narration(self, speech: bool = False) -> None:
        """The next chunk request also asks the server to narrate (and speak, with `speech`); the
        chunk is not delayed by it. Fetch the result with `narration()`."""
        self._narration_ask = {"narrate": True, "speech": speech}

    def narration(self, wait_s: float = 30.0) -> NarrationReply | None:
        """The latest narration the server started, waiting up to `wait_s` for it to be done; None
        if it is still being made. Errors are raised (this is not the control loop)."""
        if self.narration_id is None:
            raise RuntimeError(
                "no narration was asked for: call request_narration() or predict_chunk(narrate=True)"
            )
        r = self.http.get(
            f"{self.url}/narration/{self.narration_id}", params={"wait": wait_s}, timeout=wait_s + 10.0
        )
        if r.status_code == 202:
            return None
        r.raise_for_status()
        doc = msgpack.unpackb(r.content, raw=False)
        return NarrationReply(
            doc["narration"], doc["narration_ms"], doc.get("narration_audio"), doc.get("sample_rate")
        )

    def predict_chunk(
        self,
        frames: dict[str, np.ndarray],
        state: np.ndarray,
        task: str | None = None,
        narrate: bool = False,
        speech: bool = False,
    ) -> np.ndarray:
        """One synchronous request outside the control loop (e.g. a chunk-returning policy API): push
        the frames into the windows, ask for a chunk, return it (steps x actions, physical units).
        With `narrate` (`speech`) the server also starts a narration: `narration()` fetches it.
        Unlike `action`, errors are raised."""
        with self._lock:
            for cam, frame in frames.items():
                key = cam if cam in self._windows else f"observation.images.{cam}"
                if key not in self._windows:
                    raise KeyError(f"camera {cam!r} is not one of the policy's {list(self._windows)}")
                self._windows[key].append(_WindowFrame(frame))
            window = {c: w.picked() for c, w in self._windows.items()}
        body = {
            "task": self.task if task is None else task,
            "observation": {
                **{c: [self._frame_doc(f) for f in fs] for c, fs in window.items()},
                "observation.state": np.asarray(state, dtype=np.float64).tolist(),
            },
        }
        if narrate or speech:
            body |= {"narrate": True, "speech": speech}
        doc = self._post("/predict", body)
        self._note_narration(doc)
        actions = np.asarray(doc["actions"], dtype=np.float64)
        if actions.ndim != 2 or actions.shape[1] != len(self.names) or not np.isfinite(actions).all():
            raise ValueError(f"bad chunk from the server: shape {actions.shape}")
        return actions

    # ----------------------------------------------------------------- network side
    def _needs_chunk(self, t: float) -> bool:
        with self._lock:
            cur = self._current
        return cur is None or cur.remaining_s(t) <= self.lead_s

    def _request(self) -> None:
        try:
            with self._lock:
                obs = self._obs
                prefix = self._rtc_prefix(obs["t"]) if self.schedule == "rtc" else None
            body = {
                "task": self.task,
                "observation": {
                    **{c: [self._frame_doc(f) for f in frames] for c, frames in obs["frames"].items()},
                    "observation.state": obs["state"],
                },
            }
            if prefix is not None:
                body["rtc"] = prefix
            ask, self._narration_ask = self._narration_ask, None
            body |= ask or {}
            t_send = time.perf_counter()
            doc = self._post("/predict", body)
            self._note_narration(doc)
            latency = time.perf_counter() - t_send
            actions = np.asarray(doc["actions"], dtype=np.float64) if doc else None
            if (
                actions is None
                or actions.ndim != 2
                or actions.shape[1] != len(self.names)
                or not np.isfinite(actions).all()
            ):
                raise ValueError(f"bad chunk from the server: {None if actions is None else actions.shape}")
            self.latencies_s.append(latency)
            with self._lock:
                self._previous, self._current = self._current, Chunk(actions, obs["t"], self.policy_fps)
                self._switch_t = obs["t"] + (0.0 if self.lockstep else latency)
        except Exception as err:  # the control loop must never see a network error
            self.errors.append(f"{type(err).__name__}: {err}")
            log.warning("chunk request failed: %s", err)
        finally:
            self._inflight = False

    def _note_narration(self, doc: dict | None) -> None:
        if doc and "narration_id" in doc:
            self.narration_id = doc["narration_id"]
        elif doc and "narration_error" in doc:
            self.errors.append(f"narration: {doc['narration_error']}")

    def _rtc_prefix(self, t: float) -> dict | None:
        cur = self._current
        if cur is None:
            return None
        start = int(math.ceil((t - cur.t0) * cur.fps))
        rest = cur.actions[start:]
        if len(rest) == 0:
            return None
        latency = float(np.median(self.latencies_s[-5:])) if self.latencies_s else 0.0
        delay = min(int(math.ceil(latency * self.policy_fps)), len(rest) - 1)
        return {"prefix": rest.tolist(), "inference_delay": max(delay, 0)}

    def _frame_doc(self, frame: _WindowFrame) -> dict:
        if frame.doc is None:
            frame.doc = encode_frame(frame.image, self.encoding)
        return frame.doc

    def _post(self, path: str, body: dict) -> dict | None:
        try:
            r = self.http.post(f"{self.url}{path}", content=msgpack.packb(body, use_bin_type=True))
            r.raise_for_status()
            return msgpack.unpackb(r.content, raw=False) if path == "/predict" else r.json()
        except Exception as err:
            if path == "/predict":
                raise
            self.errors.append(f"{path}: {type(err).__name__}: {err}")
            return None

    def close(self) -> None:
        self.http.close()

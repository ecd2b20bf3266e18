"""Opportunistic micro-batching for the server's single model thread.

Every request is submitted to one worker thread. When the thread picks a request up, it also takes
the compatible requests that arrived while the model was busy (up to `max_batch`) and answers them
with one batched forward. Nothing waits for a batch to fill: an idle server answers a lone request
at once, a loaded one amortises the model call over the queue. A deterministic head (golf) answers
a batched request exactly as it would alone (up to float rounding); a flow head draws each row's
noise from the batch's draw, so with `noise_seed` set only a lone request repeats bit for bit.
"""

from __future__ import annotations

import asyncio
import threading
from collections import deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import torch

from ..feature_keys import OBS_AUDIO


@dataclass
class _Pending:
    obs: dict
    future: asyncio.Future
    loop: asyncio.AbstractEventLoop


def model_thread() -> ThreadPoolExecutor:
    """The single thread a served policy runs on. Load the policy on it too, and run no torch kernel on
    other threads: torch's OpenMP pool is per calling thread, and with a second pool alive (e.g. the
    main thread's, from loading) libgomp manages more threads than CPUs and spins 100 times instead of
    300,000 between parallel regions, which made the CPU preset's forward much slower (README)."""
    return ThreadPoolExecutor(max_workers=1, thread_name_prefix="neon-model")


def batch_signature(obs: dict) -> tuple | None:
    """Requests with equal signatures can share one forward; None: this request runs alone.

    Only whole frame windows batch (the server turns single frames into their caller's window
    before this; a lone frame would feed the policy's own history). RTC prefixes and audio windows
    run alone."""
    if "rtc" in obs or OBS_AUDIO in obs:
        return None
    cams = [k for k in obs if k.startswith("observation.images.")]
    if not cams or not all(isinstance(obs[k], list) for k in cams):  # windows are lists of frames
        return None
    windows = [(k, len(obs[k]), tuple(obs[k][0].shape)) for k in cams]
    return tuple(sorted(windows + [(k, v.shape) for k, v in obs.items() if isinstance(v, torch.Tensor)]))


class MicroBatcher:
    """Runs `run_batch(list_of_obs) -> list_of_results` on one thread, batching what has queued up."""

    def __init__(
        self,
        run_batch: Callable[[list[dict]], list[dict]],
        max_batch: int = 1,
        executor: ThreadPoolExecutor | None = None,
    ):
        """`executor`: the one-thread executor to run the model on (default: a new one); pass the one
        that loaded the policy (see `model_thread`)."""
        if max_batch < 1:
            raise ValueError(f"max_batch must be at least 1, got {max_batch}")
        self.run_batch, self.max_batch = run_batch, max_batch
        self.executor = executor or model_thread()
        self._pending: deque[_Pending] = deque()
        self._lock = threading.Lock()
        self.batch_sizes: dict[int, int] = {}  # batch size -> forwards run with it

    async def submit(self, obs: dict) -> dict:
        loop = asyncio.get_running_loop()
        item = _Pending(obs, loop.create_future(), loop)
        with self._lock:
            self._pending.append(item)
        self.executor.submit(self._drain_one_batch)  # one drain per request: none is ever left behind
        return await item.future

    async def call(self, fn: Callable[[], object]) -> object:
        """Run `fn` on the model thread, after everything submitted before it."""
        return await asyncio.get_running_loop().run_in_executor(self.executor, fn)

    def shutdown(self) -> None:
        self.executor.shutdown(wait=False)

    def _take_batch(self) -> list[_Pending]:
        with self._lock:
            if not self._pending:
                return []  # an earlier drain already answered this request inside its batch
            first = self._pending.popleft()
            batch, skipped = [first], []
            key = batch_signature(first.obs)
            while key is not None and self._pending and len(batch) < self.max_batch:
                item = self._pending.popleft()
                (batch if batch_signature(item.obs) == key else skipped).append(item)
            self._pending.extendleft(reversed(skipped))
            return batch

    def _drain_one_batch(self) -> None:
        batch = self._take_batch()
        if not batch:
            return
        self.batch_sizes[len(batch)] = self.batch_sizes.get(len(batch), 0) + 1
        try:
            results: list = self.run_batch([p.obs for p in batch])
        except Exception as err:  # noqa: BLE001 - handed to every waiting request, raised there
            results = [err] * len(batch)
        for item, result in zip(batch, results, strict=True):
            item.loop.call_soon_threadsafe(_resolve, item.future, result)


def _resolve(future: asyncio.Future, result) -> None:
    if future.cancelled():
        return
    if isinstance(result, BaseException):
        future.set_exception(result)
    else:
        future.set_result(result)

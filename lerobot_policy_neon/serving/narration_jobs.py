"""Narrations the server is making or has made, on a thread of their own: a /predict that asks
for one is answered as soon as its chunk is ready, with an id; GET /narration/<id> gives the text
(and speech) when it is done. The model thread never waits for a narration."""

from __future__ import annotations

import asyncio
import itertools
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor


class NarratorBusy(RuntimeError):
    pass


class NarrationJobs:
    def __init__(self, narrate: Callable[[dict, bool], dict], max_pending: int = 2, keep: int = 32):
        self._narrate, self.max_pending, self.keep = narrate, max_pending, keep
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="neon-narrator")
        self._jobs: OrderedDict[str, Future] = OrderedDict()
        self._ids = itertools.count(1)

    def submit(self, obs: dict, speech: bool) -> str:
        pending = sum(not f.done() for f in self._jobs.values())
        if pending >= self.max_pending:
            raise NarratorBusy(f"busy: {pending} narrations already in progress")
        job = f"n{next(self._ids)}"
        self._jobs[job] = self._thread.submit(self._narrate, obs, speech)
        while len(self._jobs) > self.keep:  # the oldest finished ones are forgotten
            oldest = next((k for k, f in self._jobs.items() if f.done()), None)
            if oldest is None:
                break
            del self._jobs[oldest]
        return job

    async def result(self, job: str, wait_s: float) -> dict | None:
        """The narration, None while it is still being made after `wait_s`; KeyError for an
        unknown id, the narration's own exception if it failed."""
        future = self._jobs[job]
        if not future.done() and wait_s > 0:
            try:
                await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(future)), wait_s)
            except TimeoutError:
                pass
        return future.result() if future.done() else None

    def shutdown(self) -> None:
        self._thread.shutdown(wait=True, cancel_futures=True)

"""The server's micro-batching: queued whole-window requests share one forward, answers unchanged."""

from __future__ import annotations

import asyncio
import copy
import threading
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
import torch
from serving_helpers import request, save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.batching import MicroBatcher, batch_signature
from lerobot_policy_neon.serving.server import PolicyWorker, build_app


@pytest.fixture(scope="module")
def worker(tmp_path_factory):
    torch.set_num_threads(1)
    ckpt = save_tiny_checkpoint(tmp_path_factory.mktemp("ckpt"))
    return PolicyWorker(*load_policy(ckpt), str(ckpt))


def window_obs(worker, k: int) -> dict:
    return worker.decode(request(window=True, state=[0.05 * k] * 17))


def test_only_whole_windows_without_rtc_or_audio_batch(worker):
    win = window_obs(worker, 0)
    assert batch_signature(win) is not None and batch_signature(win) == batch_signature(window_obs(worker, 1))
    assert batch_signature(worker.decode(request())) is None  # one frame: feeds the policy's own history
    assert batch_signature({**win, "rtc": {}}) is None
    with pytest.raises(ValueError, match="max_batch"):
        MicroBatcher(worker.predict_batch, 0)


def test_requests_queued_behind_a_busy_model_are_answered_by_one_forward(worker):
    batcher = MicroBatcher(worker.predict_batch, max_batch=4)
    alone = [worker.predict(window_obs(worker, k)) for k in range(5)]
    single_frame = worker.decode(request())
    gate = threading.Event()

    async def main():
        batcher.executor.submit(gate.wait)  # the model is busy while the requests arrive
        tasks = [asyncio.ensure_future(batcher.submit(window_obs(worker, k))) for k in range(2)]
        tasks.append(asyncio.ensure_future(batcher.submit(copy.deepcopy(single_frame))))
        tasks += [asyncio.ensure_future(batcher.submit(window_obs(worker, k))) for k in range(2, 5)]
        await asyncio.sleep(0.2)
        gate.set()
        return await asyncio.gather(*tasks)

    try:
        out = asyncio.run(main())
    finally:
        batcher.shutdown()
    windows = out[:2] + out[3:]
    assert [r["batch_size"] for r in windows] == [4, 4, 4, 4, 1]  # max_batch caps the first forward
    assert out[2]["batch_size"] == 1 and batcher.batch_sizes == {4: 1, 1: 2}
    for got, ref in zip(windows, alone, strict=True):  # each row is what the request gets alone
        assert torch.allclose(torch.tensor(got["actions"]), torch.tensor(ref["actions"]), atol=1e-5)
    assert windows[0]["actions"] != windows[1]["actions"]  # the rows are not one answer copied


def test_a_failing_forward_fails_every_request_in_its_batch_and_the_next_one_runs(worker):
    calls = []

    def run_batch(observations):
        calls.append(len(observations))
        if len(calls) == 1:
            raise RuntimeError("model fault")  # stand-in for a device error in the forward
        return worker.predict_batch(observations)

    batcher = MicroBatcher(run_batch, max_batch=8)
    gate = threading.Event()

    async def main():
        batcher.executor.submit(gate.wait)
        first = [asyncio.ensure_future(batcher.submit(window_obs(worker, k))) for k in range(3)]
        await asyncio.sleep(0.1)
        gate.set()
        failed = await asyncio.gather(*first, return_exceptions=True)
        return failed, await batcher.submit(window_obs(worker, 0))

    try:
        failed, later = asyncio.run(main())
    finally:
        batcher.shutdown()
    assert all(isinstance(e, RuntimeError) and "model fault" in str(e) for e in failed)
    assert calls == [3, 1] and len(later["actions"]) == 16


def test_concurrent_http_clients_get_their_own_chunks(worker):
    docs = [request(window=True, state=[0.05 * k] * 17) for k in range(6)]
    alone = [worker.predict(worker.decode(copy.deepcopy(d)))["actions"] for d in docs]
    with ServerThread(build_app(worker, max_batch=4)) as server:

        def post(doc):
            return httpx.post(f"{server.url}/predict", json=doc, timeout=60)

        with ThreadPoolExecutor(6) as pool:
            replies = list(pool.map(post, docs))
        metrics = httpx.get(f"{server.url}/metrics").text
    assert [r.status_code for r in replies] == [200] * 6
    for r, ref in zip(replies, alone, strict=True):
        assert torch.allclose(torch.tensor(r.json()["actions"]), torch.tensor(ref), atol=1e-5)
    assert "neon_model_batches_total{size=" in metrics

"""Client + safety layer against a real server that misbehaves: stalls, NaN chunks, wrong widths,
and being killed and restarted mid-episode. Every control tick must stay within limits."""

import time

import numpy as np
import pytest
from serving_helpers import frame, save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.g1.safety import SafetyConfig, SafetyLayer
from lerobot_policy_neon.serving.background import ServerThread, free_port
from lerobot_policy_neon.serving.client import NeonClient
from lerobot_policy_neon.serving.server import PolicyWorker, build_app

pytestmark = pytest.mark.slow


class FaultyWorker(PolicyWorker):
    """The real worker, with faults switched on by the test (a real model behind a real server)."""

    mode = "ok"

    def predict(self, obs):
        out = super().predict(obs)
        if self.mode == "stall":
            time.sleep(2.0)
        elif self.mode == "nan":
            out["actions"][0][3] = float("nan")
        elif self.mode == "narrow":
            out["actions"] = [row[:10] for row in out["actions"]]
        return out


def test_client_and_safety_ride_out_every_server_fault(tmp_path):
    policy, pre, post = load_policy(save_tiny_checkpoint(tmp_path))
    worker = FaultyWorker(policy, pre, post)
    port = free_port()
    server = ServerThread(build_app(worker), port=port).start()
    client = NeonClient(server.url, task="reach the red marker", timeout_s=0.5)
    safety = SafetyLayer(client.names, SafetyConfig(fps=50, watchdog_s=0.3))
    outs, chunks_at_restart = [], None
    t0 = time.perf_counter()
    schedule = [(1.0, "ok"), (2.0, "nan"), (3.0, "narrow"), (5.5, "stall"), (6.5, "killed"), (60.0, "ok")]
    killed = False
    state = np.zeros(17)
    k = 0

    def resumed() -> bool:
        return chunks_at_restart is not None and len(client.latencies_s) >= chunks_at_restart + 2

    # the control clock is the wall clock; after 9 s it runs on until fresh chunks flow again (a loaded
    # machine answers slower), at most 60 s
    while (t := time.perf_counter() - t0) < 9.0 or (not resumed() and t < 60.0):
        k += 1
        mode = next(m for end, m in schedule if t < end)
        if mode == "killed" and not killed:
            server.stop()
            killed = True
        elif mode != "killed":
            if killed:  # the server comes back on the same port
                server = ServerThread(build_app(worker), port=port).start()
                killed, chunks_at_restart = False, len(client.latencies_s)
            worker.mode = mode
        client.observe(t, {"ego_view": frame(k % 3)}, state)
        outs.append(safety.step(client.action(t), t))
        time.sleep(max(0.0, k / 50 - (time.perf_counter() - t0)))
    server.stop()
    client.close()

    out = np.asarray(outs)
    lo, hi = safety.lo, safety.hi
    assert np.isfinite(out).all() and (out >= lo - 1e-9).all() and (out <= hi + 1e-9).all()
    steps = np.diff(np.vstack([safety.safe, out]), axis=0)
    assert (np.abs(steps) <= safety.max_step + 1e-9).all()
    assert (np.abs(np.diff(steps, axis=0)) <= safety.max_step_change + 1e-9).all()
    assert any("bad chunk" in e for e in client.errors)  # NaN and narrow chunks were refused
    assert any("Connect" in e or "Timeout" in e for e in client.errors)  # the network failures
    assert any(i["kind"] == "watchdog" for i in safety.interventions)  # the stall / outage was held
    assert chunks_at_restart is not None
    assert resumed(), "fresh chunks must flow again once the server is back"

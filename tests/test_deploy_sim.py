"""`neon deploy-sim`: the sim G1 through client -> HTTP -> server -> policy -> safety layer."""

import numpy as np
import pytest
from helpers import run_cli
from serving_helpers import save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.evaluation.chunked_rollout import rollout_episode
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.client import NeonClient
from lerobot_policy_neon.serving.deploy_sim import run_episodes
from lerobot_policy_neon.serving.safety import SafetyConfig
from lerobot_policy_neon.serving.server import PolicyWorker, build_app
from lerobot_policy_neon.sim.env import NeonG1Env

pytestmark = pytest.mark.slow


def test_lockstep_deployment_sends_what_in_process_evaluation_executes(tmp_path):
    ckpt = save_tiny_checkpoint(tmp_path / "ckpt")
    policy, pre, post = load_policy(ckpt)
    env = NeonG1Env(task="reach", image_size=64)
    seeds = [5000, 5001]
    in_process = [rollout_episode(policy, pre, post, env, s, delay=0, horizon=16, rtc=False) for s in seeds]
    unlimited = SafetyConfig(fps=10, max_joint_speed=1e9, max_joint_accel=1e12, max_command_rate=1e9)
    trace = []
    with ServerThread(build_app(PolicyWorker(policy, pre, post))) as server:
        client = NeonClient(server.url, task="", lead_s=-0.05, lockstep=True, encoding="raw", timeout_s=30)
        report = run_episodes(client, env, seeds, lockstep=True, safety_config=unlimited, trace=trace)
        client.close()
    for sent, ref in zip(trace, in_process, strict=True):
        lo, hi = env.action_space.low, env.action_space.high
        np.testing.assert_allclose(sent, np.clip(ref.actions, lo, hi), atol=1e-4)
    assert report["pc_success"] == 100.0 * np.mean([r.success for r in in_process])
    assert report["client_errors"] == 0


def rrd_entities(path) -> set[str]:
    """Entity paths of a rerun recording, read back with rerun's own API."""
    from rerun.experimental import RrdReader

    return set(RrdReader(str(path)).store().schema().entity_paths())


def test_neon_deploy_sim_cli_with_a_recorded_live_view(tmp_path):
    ckpt = save_tiny_checkpoint(tmp_path / "ckpt")
    rrd = tmp_path / "live.rrd"
    args = ["deploy-sim", f"--policy.path={ckpt}", "--task=reach_point", "--episodes=1", f"--display={rrd}"]
    proc = run_cli("neon", args)
    assert '"pc_success"' in proc.stdout and '"client_errors": 0' in proc.stdout
    names = NeonG1Env(task="reach_point", image_size=64).names
    expected = {"/camera/ego_view", "/policy/chunk", "/policy/request_latency_ms"}
    expected |= {f"/joints/{kind}/{n}" for kind in ("commanded", "measured") for n in names}
    assert expected <= rrd_entities(rrd)


def test_live_view_logs_safety_interventions(tmp_path):
    from lerobot_policy_neon.serving.live_view import LiveView
    from lerobot_policy_neon.serving.safety import SafetyLayer

    env = NeonG1Env(task="reach_point", image_size=64)
    safety = SafetyLayer(env.names, SafetyConfig(fps=10))
    safety.step(np.full(len(env.names), 99.0), 0.0)  # outside every limit: clamped
    view = LiveView(str(tmp_path / "safety.rrd"))
    view.at(0.0)
    view.interventions(safety.interventions)
    view.close()
    assert [n["kind"] for n in safety.interventions] == ["clamped"]
    assert "/safety/intervention" in rrd_entities(tmp_path / "safety.rrd")

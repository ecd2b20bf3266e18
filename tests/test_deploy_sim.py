"""`neon deploy-sim`: the sim G1 through client -> HTTP -> server -> policy -> safety layer."""

import numpy as np
import pytest
from helpers import run_cli
from serving_helpers import save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.evaluation.chunked_rollout import ChunkScheduleActor
from lerobot_policy_neon.g1.safety import SafetyConfig, SafetyLayer
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.client import NeonClient
from lerobot_policy_neon.serving.deploy_sim import run_episodes
from lerobot_policy_neon.serving.server import PolicyWorker, build_app
from lerobot_policy_neon.sim.env import NeonG1Env
from lerobot_policy_neon.sim.rollout import run_episode

pytestmark = pytest.mark.slow


class SafeInProcess:
    """The in-process reference with the same safety layer in front of the sim as deploy-sim has."""

    def __init__(self, actor, safety, fps):
        self.actor, self.safety, self.fps = actor, safety, fps

    def reset(self, env):
        self.actor.reset(env)
        self.safety.reset(np.where([n.startswith("loco.") for n in env.names], 0.0, env.state()))
        self.k = 0

    def act(self, env, obs):
        cmd = self.safety.step(self.actor.act(env, obs), self.k / self.fps, tilt_rad=env.tilt())
        self.k += 1
        return cmd.astype(np.float32)


@pytest.mark.parametrize("encoding", ["raw", "jpeg"])
def test_lockstep_deployment_with_the_default_limits_matches_in_process_evaluation(tmp_path, encoding):
    """The real safety limits on both sides. Raw frames: the chain sends exactly the in-process
    commands. JPEG (deploy-sim's default): the policy sees compressed frames, so the commands differ
    by what compression does to this tiny random policy's outputs, bounded here, never by a limit."""
    ckpt = save_tiny_checkpoint(tmp_path / "ckpt")
    policy, pre, post = load_policy(ckpt)
    env = NeonG1Env(task="reach", image_size=64)
    seeds, limits = [5000, 5001], SafetyConfig(fps=10)
    reference = SafeInProcess(
        ChunkScheduleActor(policy, pre, post, delay=0, horizon=16, rtc=False),
        SafetyLayer(env.names, limits),
        10,
    )
    in_process = [run_episode(env, reference, s) for s in seeds]
    trace = []
    with ServerThread(build_app(PolicyWorker(policy, pre, post))) as server:
        client = NeonClient(server.url, task="", lead_s=-0.05, lockstep=True, encoding=encoding, timeout_s=30)
        report = run_episodes(client, env, seeds, lockstep=True, safety_config=limits, trace=trace)
        client.close()
    layer = SafetyLayer(env.names, limits)
    for sent, ref in zip(trace, in_process, strict=True):
        ref = np.asarray(ref.actions)
        assert len(sent) == len(ref)
        steps = np.diff(sent, axis=0)
        assert (np.abs(steps) <= layer.max_step + 1e-6).all()  # the real velocity limits held
        if encoding == "raw":
            np.testing.assert_allclose(sent, ref, atol=1e-4)
        else:
            assert 0 < np.abs(sent - ref).max() < 0.02  # measured: 0.002 rad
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
    from lerobot_policy_neon.g1.safety import SafetyLayer
    from lerobot_policy_neon.serving.live_view import LiveView

    env = NeonG1Env(task="reach_point", image_size=64)
    safety = SafetyLayer(env.names, SafetyConfig(fps=10))
    safety.step(np.full(len(env.names), 99.0), 0.0)  # outside every limit: clamped
    view = LiveView(str(tmp_path / "safety.rrd"))
    view.at(0.0)
    view.interventions(safety.interventions)
    view.close()
    assert [n["kind"] for n in safety.interventions] == ["clamped"]
    assert "/safety/intervention" in rrd_entities(tmp_path / "safety.rrd")

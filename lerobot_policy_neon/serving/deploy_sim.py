"""`neon deploy-sim`: the whole deployment chain without hardware.

The sim G1 runs its control loop through `NeonClient` -> HTTP on loopback -> `neon serve`'s app ->
the policy, and every command passes the safety layer before it reaches the sim. `lockstep` runs
on the sim's clock (each request answered before the next tick: the same schedule as in-process
evaluation); otherwise the loop runs in real time at the sim's rate and latency is real.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from ..evaluation.checkpoint import load_policy
from ..g1.safety import SafetyConfig, SafetyLayer
from ..sim.env import NeonG1Env
from ..sim.rollout import run_episode
from .background import ServerThread
from .batching import model_thread
from .client import NeonClient
from .live_view import LiveView
from .server import PolicyWorker, build_app


class ClientActor:
    """What a robot computer runs, as an episode actor for `sim/rollout.py`: the observation goes to
    `NeonClient`, the client's action passes the safety layer (with the IMU tilt for its fall
    latch), and the layer's command is what the sim executes. Without `lockstep` each tick waits for
    its slot on the wall clock, so the policy's latency is real."""

    def __init__(self, client: NeonClient, safety: SafetyLayer, fps: float, *, lockstep: bool, view=None):
        self.client, self.safety, self.fps, self.lockstep, self.view = client, safety, fps, lockstep, view
        self.clock = 0.0  # the live view's time line across episodes

    def reset(self, env) -> None:
        self.client.task = env.task_description
        self.client.reset()
        self.safety.reset(np.where([n.startswith("loco.") for n in env.names], 0.0, env.state()))
        self.k, self.t_start = 0, time.perf_counter()

    def act(self, env, obs) -> np.ndarray:
        if self.lockstep:
            t = self.k / self.fps
        else:
            time.sleep(max(0.0, self.k / self.fps - (time.perf_counter() - self.t_start)))
            t = time.perf_counter() - self.t_start
        chunks, notes = len(self.client.latencies_s), len(self.safety.interventions)
        self.client.observe(t, obs["pixels"], obs["agent_pos"])
        cmd = self.safety.step(self.client.action(t), t, tilt_rad=env.tilt())
        if self.view is not None:
            self.view.at(self.clock + self.k / self.fps)
            self.view.frames(obs["pixels"])
            self.view.joints("measured", env.names, obs["agent_pos"])
            self.view.joints("commanded", env.names, cmd)
            if len(self.client.latencies_s) > chunks:
                self.view.chunk(self.client.latencies_s[-1])
            self.view.interventions(self.safety.interventions[notes:])
        self.k += 1
        return cmd.astype(np.float32)


def run_episodes(
    client: NeonClient,
    env: NeonG1Env,
    seeds,
    *,
    lockstep: bool,
    safety_config: SafetyConfig | None = None,
    trace: list | None = None,
    view: LiveView | None = None,
) -> dict:
    """Episodes through client + safety layer; `trace` collects each episode's sent commands;
    `view` shows frames, commanded vs measured joints, chunks, latency and interventions."""
    fps = env.metadata["render_fps"]
    safety = SafetyLayer(env.names, safety_config or SafetyConfig(fps=fps))
    actor = ClientActor(client, safety, fps, lockstep=lockstep, view=view)
    wins, steps, interventions = 0, 0, 0
    for seed in seeds:
        episode = run_episode(env, actor, seed)
        actor.clock += episode.steps / fps
        steps += episode.steps
        if trace is not None:
            trace.append(np.asarray(episode.actions))
        wins += episode.success
        interventions += len(safety.interventions)
        safety.interventions.clear()
    return {
        "episodes": len(seeds),
        "pc_success": 100.0 * wins / len(seeds),
        "steps": steps,
        "safety_interventions": interventions,
        "request_latency_ms_p50": round(1e3 * statistics.median(client.latencies_s), 2)
        if client.latencies_s
        else None,
        "client_errors": len(client.errors),
    }


def deploy_sim(
    policy_path: str,
    task: str,
    episodes: int = 10,
    seed: int = 5000,
    *,
    lockstep: bool = True,
    schedule: str = "linear",
    image_size: int | None = None,
    encoding: str = "jpeg",
    safety_config: SafetyConfig | None = None,
    display: str | None = None,
) -> dict:
    """`display`: "" opens a rerun viewer, "<file>.rrd" records to a file (serving/live_view.py)."""
    view = LiveView(display, "neon_deploy_sim") if display is not None else None
    executor = model_thread()  # loads the policy and runs it, as in `neon serve`
    policy, pre, post = executor.submit(load_policy, policy_path).result()
    worker = PolicyWorker(policy, pre, post, policy_path)
    size = image_size or policy.config.image_size
    env = NeonG1Env(task=task, image_size=size, control_mode=policy.config.control_mode)
    with ServerThread(build_app(worker, executor=executor)) as server:
        # lockstep: a new chunk exactly when the last one is used up, as in-process evaluation does
        lead = -0.5 / env.metadata["render_fps"] if lockstep else None
        client = NeonClient(
            server.url,
            task="",
            schedule=schedule,
            lead_s=lead,
            lockstep=lockstep,
            timeout_s=10,
            encoding=encoding,
        )
        try:
            seeds = range(seed, seed + episodes)
            return run_episodes(client, env, seeds, lockstep=lockstep, safety_config=safety_config, view=view)
        finally:
            client.close()
            env.close()
            if view is not None:
                view.close()

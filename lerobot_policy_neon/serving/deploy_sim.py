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
from ..sim.env import NeonG1Env
from .background import ServerThread
from .batching import model_thread
from .client import NeonClient
from .live_view import LiveView
from .safety import SafetyConfig, SafetyLayer
from .server import PolicyWorker, build_app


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
    wins, steps, interventions, clock = 0, 0, 0, 0.0
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        client.task = env.task_description
        client.reset()
        safety.reset(np.where([n.startswith("loco.") for n in env.names], 0.0, obs["agent_pos"]))
        t_start, sent = time.perf_counter(), []
        for k in range(env.task_obj.max_steps):
            t = k / fps if lockstep else time.perf_counter() - t_start
            chunks, notes = len(client.latencies_s), len(safety.interventions)
            client.observe(t, obs["pixels"], obs["agent_pos"])
            cmd = safety.step(client.action(t), t)
            sent.append(cmd)
            if view is not None:
                view.at(clock + k / fps)
                view.frames(obs["pixels"])
                view.joints("measured", env.names, obs["agent_pos"])
                view.joints("commanded", env.names, cmd)
                if len(client.latencies_s) > chunks:
                    view.chunk(client.latencies_s[-1])
                view.interventions(safety.interventions[notes:])
            obs, _, done, _, info = env.step(cmd.astype(np.float32))
            steps += 1
            if not lockstep:
                time.sleep(max(0.0, (k + 1) / fps - (time.perf_counter() - t_start)))
            if done:
                break
        clock += (k + 1) / fps
        if trace is not None:
            trace.append(np.asarray(sent))
        wins += bool(info["is_success"])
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

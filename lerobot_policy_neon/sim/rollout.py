"""The one loop that steps the G1 sim with an actor.

An actor has `reset(env)` and `act(env, obs) -> action`: the scripted expert and the baselines
(sim/), a checkpoint (`evaluation/policy_actor.py`), a policy on a robot's chunk schedule
(`evaluation/chunked_rollout.py`), `NeonClient` + the safety layer (`serving/deploy_sim.py`).
`run_episode` reports success, why an episode failed, how many steps ran, the actions executed
and, when asked, the LeRobot frames it saw and did.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Episode:
    success: bool
    failure: str  # "" on success or time-out; else the task's reason ("touched block_red", "fell")
    steps: int
    frames: list[dict] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    actions: list[np.ndarray] = field(default_factory=list)  # what was executed, step by step


def frame_from_obs(obs: dict, action: np.ndarray, task: str) -> dict:
    frame = {f"observation.images.{c}": img for c, img in obs["pixels"].items()}
    frame["observation.state"] = obs["agent_pos"].astype(np.float32)
    for key, value in obs.get("robot_state", {}).items():  # eef_state, lidar
        frame[f"observation.{key}"] = np.asarray(value, dtype=np.float32)
    frame["action"] = np.asarray(action, dtype=np.float32)
    frame["task"] = task
    return frame


def run_episode(
    env,
    actor,
    seed: int,
    options: dict | None = None,
    settle_steps: int = 0,
    record: bool = False,
    on_step: Callable[[object, dict], None] | None = None,
) -> Episode:
    """One episode from `env.reset(seed)` driven by `actor`. With `settle_steps`, it goes on that
    many steps after success holding the last targets, so the transitions that completed the task
    are followed by frames showing it (an inverse dynamics model labels a step from the next frame).
    Success is judged on the state the episode ends in (what a replay of it must reproduce).
    `on_step(env, obs)` sees the first observation and every one after a step (e.g. to render)."""
    obs, _ = env.reset(seed=seed, options=options)
    actor.reset(env)
    if on_step is not None:
        on_step(env, obs)
    frames, reached, extra, info, action, steps = [], False, 0, {"is_success": False}, None, 0
    executed = []
    for _ in range(env.task_obj.max_steps + settle_steps):
        if not reached and steps >= env.task_obj.max_steps:
            break  # out of time: settle steps only follow a success
        action = action if reached else actor.act(env, obs)  # settling holds the last targets
        if record:
            frames.append(frame_from_obs(obs, action, env.task_description))
        obs, _, done, _, info = env.step(action)
        executed.append(np.asarray(action))
        steps += 1
        if on_step is not None:
            on_step(env, obs)
        if info.get("fell") or (done and not info["is_success"]):
            break
        if reached or info["is_success"]:
            if extra >= settle_steps:
                break
            reached, extra = True, extra + 1
    success = bool(info["is_success"]) and not info.get("fell")
    return Episode(success, info.get("failure", ""), steps, frames, info, executed)

"""Sim rollouts that execute action chunks the way a real robot does, and measure the seams.

On hardware, inference for the next chunk starts while the current chunk is still executing and
returns `delay` control steps later. This replays that schedule deterministically in the sim: every
chunk runs for `horizon` steps; `delay` steps before the switch the policy is queried on the current
observation (with the unexecuted rest of the current chunk as the RTC prefix when `rtc` is on), the
old chunk keeps running for those `delay` steps, and execution continues from step `delay` of the new
chunk. Smoothness is measured on the executed joint targets.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from lerobot.envs.utils import preprocess_observation

from ..model.frame_window import FrameWindow


@dataclass
class Rollout:
    actions: np.ndarray  # (T, A) executed targets, physical units
    boundaries: list[int] = field(default_factory=list)  # step index where a new chunk took over
    success: bool = False


def observation_batch(obs: dict, task: str, windows: dict[str, FrameWindow]) -> dict:
    """A gym observation as the policy's batch of one, each camera pushed through its frame window;
    the env's `robot_state` extras (eef_state, lidar) become `observation.<name>`."""
    batch = preprocess_observation({k: v for k, v in obs.items() if k in ("pixels", "agent_pos")})
    for key, value in obs.get("robot_state", {}).items():
        batch[f"observation.{key}"] = torch.as_tensor(value, dtype=torch.float32)[None]
    for key, window in windows.items():
        batch[key] = window.push(batch[key])
    batch["task"] = [task]
    return batch


def rollout_episode(policy, pre, post, env, seed: int, *, delay: int, horizon: int, rtc: bool) -> Rollout:
    """One episode with inference latency of `delay` steps and chunk switches every `horizon` steps."""
    cfg = policy.config
    if not 0 <= delay < horizon <= cfg.chunk_size:
        raise ValueError(f"need 0 <= delay ({delay}) < horizon ({horizon}) <= chunk_size ({cfg.chunk_size})")
    if cfg.use_relative_actions:
        raise ValueError("chunked rollouts replay absolute-action policies (use_relative_actions=False)")
    policy.reset()
    obs, _ = env.reset(seed=seed)
    windows = {k: FrameWindow(cfg.n_obs_frames, cfg.frame_stride) for k in cfg.cameras}

    def infer(batch, prefix):
        model_in = pre(batch)
        kwargs = {}
        if prefix is not None:
            kwargs = {"inference_delay": delay, "prev_chunk_left_over": prefix, "execution_horizon": horizon}
        chunk = policy.predict_action_chunk(model_in, **kwargs)
        return chunk[0], post(chunk)[0].cpu().numpy()

    executed, boundaries, info = [], [], {"is_success": False}
    chunk, actions, pending, i = None, None, None, 0
    for _ in range(env.task_obj.max_steps):
        batch = observation_batch(obs, env.task_description, windows)
        if chunk is None:
            chunk, actions = infer(batch, None)
        elif i == horizon - delay:  # the next chunk's inference starts now and lands `delay` steps later
            pending = infer(batch, chunk[i:].clone() if rtc else None)
        if i == horizon:
            (chunk, actions), pending, i = pending, None, delay
            boundaries.append(len(executed))
        obs, _, done, _, info = env.step(actions[i])
        executed.append(actions[i])
        i += 1
        if done:
            break
    return Rollout(np.asarray(executed), boundaries, bool(info["is_success"]))


def smoothness(rollouts: list[Rollout], fps: float) -> dict:
    """Step-to-step jump at chunk boundaries vs inside chunks (L2 over joints, rad) and RMS jerk."""
    seam, inside, jerk = [], [], []
    for r in rollouts:
        steps = np.linalg.norm(np.diff(r.actions, axis=0), axis=1)  # steps[k]: a[k+1] - a[k]
        at = {b - 1 for b in r.boundaries if b >= 1}
        seam += [steps[k] for k in at if k < len(steps)]
        inside += [s for k, s in enumerate(steps) if k not in at]
        if len(r.actions) > 3:
            jerk.append(np.diff(r.actions, n=3, axis=0) * fps**3)
    all_jerk = np.concatenate(jerk) if jerk else np.zeros((0, 1))
    return {
        "boundary_jump_rad": float(np.mean(seam)) if seam else float("nan"),
        "inside_step_rad": float(np.mean(inside)) if inside else float("nan"),
        "rms_jerk_rad_s3": float(np.sqrt(np.mean(all_jerk**2))) if all_jerk.size else float("nan"),
        "boundaries": len(seam),
    }

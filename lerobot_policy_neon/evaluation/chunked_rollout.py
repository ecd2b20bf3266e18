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

from ..model.frame_window import FrameWindow
from ..sim.env_processor import policy_batch
from ..sim.rollout import run_episode


@dataclass
class Rollout:
    actions: np.ndarray  # (T, A) executed targets, physical units
    boundaries: list[int] = field(default_factory=list)  # step index where a new chunk took over
    success: bool = False


class ChunkScheduleActor:
    """A policy's chunks executed on a robot's schedule (see the module docstring), as an episode
    actor for `sim/rollout.py`. `boundaries` lists the steps where a new chunk took over."""

    def __init__(self, policy, pre, post, *, delay: int, horizon: int, rtc: bool):
        cfg = policy.config
        if not 0 <= delay < horizon <= cfg.chunk_size:
            raise ValueError(
                f"need 0 <= delay ({delay}) < horizon ({horizon}) <= chunk_size ({cfg.chunk_size})"
            )
        if cfg.use_relative_actions:
            raise ValueError("chunked rollouts replay absolute-action policies (use_relative_actions=False)")
        self.policy, self.pre, self.post = policy, pre, post
        self.delay, self.horizon, self.rtc = delay, horizon, rtc

    def reset(self, env) -> None:
        cfg = self.policy.config
        self.policy.reset()
        self.windows = {k: FrameWindow(cfg.n_obs_frames, cfg.frame_stride) for k in cfg.cameras}
        self.chunk = self.actions = self.pending = None
        self.i, self.step, self.boundaries = 0, 0, []

    def _infer(self, batch, prefix):
        kwargs = {}
        if prefix is not None:
            kwargs = {
                "inference_delay": self.delay,
                "prev_chunk_left_over": prefix,
                "execution_horizon": self.horizon,
            }
        chunk = self.policy.predict_action_chunk(self.pre(batch), **kwargs)
        return chunk[0], self.post(chunk)[0].cpu().numpy()

    def act(self, env, obs) -> np.ndarray:
        batch = policy_batch(obs, env.task_description)
        for key, window in self.windows.items():
            batch[key] = window.push(batch[key])
        if self.chunk is None:
            self.chunk, self.actions = self._infer(batch, None)
        elif (
            self.i == self.horizon - self.delay
        ):  # the next chunk's inference starts now, lands `delay` later
            self.pending = self._infer(batch, self.chunk[self.i :].clone() if self.rtc else None)
        if self.i == self.horizon:
            (self.chunk, self.actions), self.pending, self.i = self.pending, None, self.delay
            self.boundaries.append(self.step)
        action = self.actions[self.i]
        self.i, self.step = self.i + 1, self.step + 1
        return action


def rollout_episode(policy, pre, post, env, seed: int, *, delay: int, horizon: int, rtc: bool) -> Rollout:
    """One episode with inference latency of `delay` steps and chunk switches every `horizon` steps."""
    actor = ChunkScheduleActor(policy, pre, post, delay=delay, horizon=horizon, rtc=rtc)
    episode = run_episode(env, actor, seed)
    return Rollout(np.asarray(episode.actions), actor.boundaries, episode.success)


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

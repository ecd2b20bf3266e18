"""A trained checkpoint as an episode actor for `sim/rollout.py` (synthetic generation, the language
benchmark, the demo), fed exactly as `lerobot-eval` feeds it: LeRobot's `preprocess_observation`,
the env's own processor (sim/env_processor.py), the policy's pre/postprocessors, `select_action`."""

from __future__ import annotations

import numpy as np
import torch

from .checkpoint import load_policy


class PolicyActor:
    def __init__(self, checkpoint: str, device: str = "cpu"):
        self.policy, self.pre, self.post = load_policy(checkpoint, device=device)

    def reset(self, env) -> None:
        self.policy.reset()  # clears its frame history and action queue, as lerobot-eval does

    @torch.no_grad()
    def act(self, env, obs) -> np.ndarray:
        from ..sim.env_processor import policy_batch

        batch = policy_batch(obs, env.task_description)
        return self.post(self.policy.select_action(self.pre(batch)))[0].cpu().numpy()

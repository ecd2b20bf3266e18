"""A trained checkpoint as an episode actor for `sim/rollout.py` (synthetic generation, the language
benchmark, the demo), fed exactly as `lerobot-eval` feeds it: LeRobot's `preprocess_observation`,
the env's own processor (sim/env_processor.py), the policy's pre/postprocessors, `select_action`
(under autocast when the policy was trained with `use_amp`, as lerobot-eval runs it)."""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np
import torch

from .checkpoint import load_policy


class PolicyActor:
    def __init__(self, checkpoint: str, device: str = "cpu"):
        self.policy, self.pre, self.post = load_policy(checkpoint, device=device)
        self.device_type = torch.device(device).type

    def reset(self, env) -> None:
        self.policy.reset()  # clears its frame history and action queue, as lerobot-eval does

    @torch.no_grad()
    def act(self, env, obs) -> np.ndarray:
        from ..sim.env_processor import policy_batch

        batch = policy_batch(obs, env.task_description)
        amp = torch.autocast(self.device_type) if self.policy.config.use_amp else nullcontext()
        with amp:
            return self.post(self.policy.select_action(self.pre(batch)))[0].float().cpu().numpy()

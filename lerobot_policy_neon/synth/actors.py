"""A trained policy as an episode actor, so `neon synth generate` can roll a checkpoint instead of
the scripted expert (spec field `policy: <checkpoint folder>`)."""

from __future__ import annotations

import numpy as np
import torch

from ..evaluation.checkpoint import load_policy


class PolicyActor:
    def __init__(self, checkpoint: str):
        self.policy, self.pre, self.post = load_policy(checkpoint)

    def reset(self, env) -> None:
        self.policy.reset()  # clears its frame history and action queue, as lerobot-eval does

    @torch.no_grad()
    def act(self, env, obs) -> np.ndarray:
        from lerobot.envs.utils import preprocess_observation

        batch = preprocess_observation({k: v for k, v in obs.items() if k in ("pixels", "agent_pos")})
        batch["task"] = [env.task_description]
        return self.post(self.policy.select_action(self.pre(batch)))[0].cpu().numpy()

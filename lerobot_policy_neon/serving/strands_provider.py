"""strands-robots provider: `create_policy("neon", host=..., port=...)` over a `neon serve` server.

    pip install 'lerobot_policy_neon[strands]'
    import lerobot_policy_neon.serving.strands_provider  # registers "neon" with strands-robots
    from strands_robots.policies import create_policy
    policy = create_policy("neon", host="gpu-box", port=8300, token="...")
    actions = policy.get_actions_sync({"observation.images.ego_view": rgb, "observation.state": q}, "wave")

Each `get_actions` adds the frames to the client's window, sends the whole window and returns
the whole chunk as one dict per step, keyed by the policy's action names (python floats), as the
strands `Policy` contract asks. The state is `observation.state` in the server's order, or one value
per action name when the state and the action share their names (Neon's G1 layout).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from strands_robots.policies import Policy, register_policy

from .client import NeonClient


class NeonStrandsPolicy(Policy):
    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8300,
        token: str | None = None,
        timeout_s: float = 5.0,
        **kwargs: Any,
    ):
        # An agent's tool call waits for its chunk (no fixed-rate loop to protect), so the timeout is
        # longer than NeonClient's 1 s control-loop default.
        self.client = NeonClient(
            f"http://{host}:{port}", task="", token=token, lockstep=True, timeout_s=timeout_s
        )
        self.robot_state_keys: list[str] = list(self.client.names)

    @property
    def provider_name(self) -> str:
        return "neon"

    def set_robot_state_keys(self, robot_state_keys: list[str]) -> None:
        if isinstance(robot_state_keys, str) or not all(isinstance(k, str) and k for k in robot_state_keys):
            raise ValueError(f"robot_state_keys must be a list of non-empty names, got {robot_state_keys!r}")
        unknown = [k for k in robot_state_keys if k not in self.client.names]
        if unknown:
            raise ValueError(f"{unknown} are not actions of this Neon policy; it emits {self.client.names}")
        self.robot_state_keys = list(robot_state_keys)

    def _state(self, obs: dict) -> np.ndarray:
        if "observation.state" in obs:
            return np.asarray(obs["observation.state"], dtype=np.float64).reshape(-1)
        missing = [n for n in self.client.names if n not in obs]
        if missing:
            raise KeyError(
                f"the observation has no 'observation.state' and lacks per-joint keys {missing[:5]}"
            )
        return np.array([float(obs[n]) for n in self.client.names])

    async def get_actions(
        self, observation_dict: dict[str, Any], instruction: str, **kwargs: Any
    ) -> list[dict]:
        frames = {
            k: np.asarray(v, dtype=np.uint8)
            for k, v in observation_dict.items()
            if isinstance(v, np.ndarray) and v.ndim == 3 and v.shape[-1] == 3
        }
        chunk = self.client.predict_chunk(frames, self._state(observation_dict), task=instruction)
        index = {n: i for i, n in enumerate(self.client.names)}
        return [{k: float(step[index[k]]) for k in self.robot_state_keys} for step in chunk]

    def reset(self, seed: int | None = None) -> None:
        self.client.reset()


register_policy("neon", lambda: NeonStrandsPolicy, aliases=["neon_vla"], overwrite=False)

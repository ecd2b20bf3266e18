"""`--env.type=neon_g1`: the G1 sim as a LeRobot EnvConfig, plus its gymnasium registrations.

Kept free of MuJoCo imports (tasks.py needs only numpy): every LeRobot CLI imports this at start-up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from ..g1.embodiment import action_names
from .tasks import TASKS  # numpy only

TASK_NAMES = tuple(TASKS)
TASK_STEPS = {name: task.max_steps for name, task in TASKS.items()}
ENTRY_POINT = "lerobot_policy_neon.sim.env:NeonG1Env"

for _task in TASK_NAMES:
    if f"neon_g1/{_task}" not in gym.registry:
        gym.register(
            id=f"neon_g1/{_task}",
            entry_point=ENTRY_POINT,
            max_episode_steps=TASK_STEPS[_task],
            kwargs={"task": _task},
        )


@EnvConfig.register_subclass("neon_g1")
@dataclass
class NeonG1EnvConfig(EnvConfig):
    task: str | None = "reach"
    fps: int = 10
    control_mode: str = "arms_only"
    image_size: int = 128
    cameras: list[str] = field(default_factory=lambda: ["ego_view"])
    eef_state: bool = False
    lidar: bool = False  # 128-ray head LiDAR as `observation.lidar` (128 x 4)
    episode_length: int | None = None  # None: the task's own step limit
    render_size: int = 256
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        if self.task not in TASK_NAMES:
            raise ValueError(
                f"--env.task={self.task!r} is not a neon_g1 task; expected one of {list(TASK_NAMES)}"
            )
        dims = len(action_names(self.control_mode))
        self.features = {
            ACTION: PolicyFeature(FeatureType.ACTION, (dims,)),
            "agent_pos": PolicyFeature(FeatureType.STATE, (dims,)),
        }
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE}
        for cam in self.cameras:
            self.features[f"pixels/{cam}"] = PolicyFeature(
                FeatureType.VISUAL, (self.image_size, self.image_size, 3)
            )
            self.features_map[f"pixels/{cam}"] = f"{OBS_IMAGES}.{cam}"
        if self.eef_state:
            self.features["eef_state"] = PolicyFeature(FeatureType.STATE, (14,))
            self.features_map["eef_state"] = "observation.eef_state"
        if self.lidar:
            self.features["lidar"] = PolicyFeature(FeatureType.STATE, (128, 4))
            self.features_map["lidar"] = "observation.lidar"

    def get_env_processors(self):
        from lerobot.processor import PolicyProcessorPipeline

        from .env_processor import NeonG1RobotStateStep

        return PolicyProcessorPipeline(steps=[NeonG1RobotStateStep()]), PolicyProcessorPipeline(steps=[])

    @property
    def package_name(self) -> str:
        return "lerobot_policy_neon.sim.env_config"

    @property
    def gym_id(self) -> str:
        return f"neon_g1/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {
            "control_mode": self.control_mode,
            "fps": self.fps,
            "image_size": self.image_size,
            "cameras": tuple(self.cameras),
            "eef_state": self.eef_state,
            "lidar": self.lidar,
            "render_size": self.render_size,
            "max_episode_steps": self.episode_length or TASK_STEPS[self.task],
        }

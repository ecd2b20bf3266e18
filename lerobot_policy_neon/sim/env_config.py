"""`--env.type=neon_g1`: the G1 sim as a LeRobot EnvConfig, plus its gymnasium registrations.

`--env.task` names one task (`reach_point`, ...) or a suite (`g1_spatial`, `g1_object`, `g1_goal`,
`g1_long`, `g1_loco`, `g1_all`): a suite evaluates one policy on each of its tasks, returned as
LeRobot's LIBERO env does, {suite: {task id: vector env}} with task ids in the order of
`sim/suites.py`, so `eval_info.json` has per-task, per-suite and overall success.

Kept free of MuJoCo imports (tasks need only numpy): every LeRobot CLI imports this at start-up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from ..feature_keys import OBS_EEF, OBS_LIDAR
from ..g1.embodiment import action_names
from .suites import is_suite, suite_groups, suite_tasks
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
    task: str | None = "reach_point"
    phrasing: str = "train"  # "heldout": instructions in phrasings no recording uses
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
        try:
            suite_groups(self.task)
        except ValueError as e:
            raise ValueError(f"--env.task={self.task!r}: {e}") from None
        if self.phrasing not in ("train", "heldout"):
            raise ValueError(f"--env.phrasing={self.phrasing!r}; expected 'train' or 'heldout'")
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
            self.features_map["eef_state"] = OBS_EEF
        if self.lidar:
            self.features["lidar"] = PolicyFeature(FeatureType.STATE, (128, 4))
            self.features_map["lidar"] = OBS_LIDAR

    def get_env_processors(self):
        from lerobot.processor import PolicyProcessorPipeline

        from .env_processor import NeonG1RobotStateStep

        return PolicyProcessorPipeline(steps=[NeonG1RobotStateStep()]), PolicyProcessorPipeline(steps=[])

    @property
    def package_name(self) -> str:
        return "lerobot_policy_neon.sim.env_config"

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        """One vector env per task of the suite (or of the single task), keyed {suite: {id: env}}."""
        if not is_suite(self.task):
            return super().create_envs(n_envs, use_async_envs)
        env_cls = gym.vector.AsyncVectorEnv if (use_async_envs and n_envs > 1) else gym.vector.SyncVectorEnv
        extra = {"context": "forkserver"} if env_cls is gym.vector.AsyncVectorEnv else {}
        out: dict[str, dict[int, gym.vector.VectorEnv]] = {}
        for suite, tasks in suite_groups(self.task).items():
            out[suite] = {}
            for tid, task in enumerate(tasks):
                kwargs = {**self.gym_kwargs, "max_episode_steps": self.episode_length or TASK_STEPS[task]}

                def make(task=task, kwargs=kwargs):
                    return gym.make(f"neon_g1/{task}", disable_env_checker=self.disable_env_checker, **kwargs)

                out[suite][tid] = env_cls(
                    [make for _ in range(n_envs)], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **extra
                )
        return out

    @property
    def gym_id(self) -> str:
        return f"neon_g1/{suite_tasks(self.task)[0]}"  # a suite's first task (create_envs makes them all)

    @property
    def gym_kwargs(self) -> dict:
        return {
            "phrasing": self.phrasing,
            "control_mode": self.control_mode,
            "fps": self.fps,
            "image_size": self.image_size,
            "cameras": tuple(self.cameras),
            "eef_state": self.eef_state,
            "lidar": self.lidar,
            "render_size": self.render_size,
            "max_episode_steps": self.episode_length or TASK_STEPS[suite_tasks(self.task)[0]],
        }

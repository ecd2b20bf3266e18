"""LeRobot configs for the simulated G1 (`--robot.type=neon_g1_sim`) and its scripted-expert
teleoperator (`--teleop.type=neon_g1_expert`). Light: no MuJoCo import until a device is built."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.robots.config import RobotConfig
from lerobot.teleoperators.config import TeleoperatorConfig

from ..g1.safety import SafetyConfig


@RobotConfig.register_subclass("neon_g1_sim")
@dataclass
class NeonG1SimConfig(RobotConfig):
    """The G1 in Neon's MuJoCo sim, with LeRobot unitree_g1 feature names (`<joint>.q`). Its safety
    layer ticks at the sim's `fps` (`safety.fps` is set from it). One task trial per LeRobot episode:
    give `episode_time_s` and `reset_time_s` the values of `--dataset.episode_time_s` and
    `--dataset.reset_time_s` (the defaults are LeRobot's), see sim/lerobot_robot.py."""

    id: str | None = "neon_g1_sim"
    task: str = "push"
    control_mode: str = "arms_only"
    fps: int = 10
    image_size: int = 128
    seed: int = 0
    episode_time_s: float = 60.0
    reset_time_s: float = 60.0
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self):
        super().__post_init__()
        self.safety.fps = float(self.fps)


@TeleoperatorConfig.register_subclass("neon_g1_expert")
@dataclass
class NeonG1ExpertConfig(TeleoperatorConfig):
    """Plays the scripted expert on the sim robot with the same id in this process."""

    id: str | None = "neon_g1_sim"

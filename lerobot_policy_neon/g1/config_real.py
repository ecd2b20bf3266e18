"""`--robot.type=neon_g1`: the real G1 through LeRobot's `unitree_g1` robot, in Neon's layout."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.robots.config import RobotConfig
from lerobot.robots.unitree_g1.config_unitree_g1 import UnitreeG1Config


@RobotConfig.register_subclass("neon_g1")
@dataclass
class NeonG1Config(RobotConfig):
    """Neon's control mode on a real G1 (or LeRobot's own G1 sim), with safety limits from the
    embodiment table. arms_only needs a locomotion controller on the wrapped robot (it drives the
    legs and waist from the remote axes); whole_body needs none (every joint is commanded)."""

    control_mode: str = "arms_only"
    g1: UnitreeG1Config = field(
        default_factory=lambda: UnitreeG1Config(controller="GrootLocomotionController")
    )
    max_joint_step: float = 0.1  # rad per control tick: larger jumps are rate-limited, never sent

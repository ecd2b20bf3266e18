"""`--robot.type=neon_g1`: the real G1 through LeRobot's `unitree_g1` robot, in Neon's layout."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.robots.config import RobotConfig
from lerobot.robots.unitree_g1.config_unitree_g1 import UnitreeG1Config

from .safety import SafetyConfig


@RobotConfig.register_subclass("neon_g1")
@dataclass
class NeonG1Config(RobotConfig):
    """Neon's control mode on a real G1 (or LeRobot's own G1 sim). Every action passes the safety
    layer (`g1/safety.py`): set `safety.fps` to the rate your loop calls send_action at (its
    per-tick limits assume it). arms_only needs a locomotion controller on the wrapped robot (it
    drives the legs and waist from the remote axes); whole_body needs none (every joint is commanded)."""

    control_mode: str = "arms_only"
    g1: UnitreeG1Config = field(
        default_factory=lambda: UnitreeG1Config(controller="GrootLocomotionController")
    )
    safety: SafetyConfig = field(default_factory=SafetyConfig)

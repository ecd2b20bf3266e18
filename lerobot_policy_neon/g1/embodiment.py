"""The G1 29-DoF joint table and Neon's control modes, by name.

Facts from the Unitree G1 fact sheet (MJCF g1_29dof_rev_1_0, Unitree URDF velocity limits, LeRobot's
``unitree_g1`` robot gains). Everything else (action/state layouts, limits, actuator maps,
modality.json) is derived from these names; nothing keeps its own index list.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Joint:
    name: str  # LeRobot unitree_g1 name, e.g. "kLeftElbow"; the feature key is f"{name}.q"
    mjcf: str  # MJCF joint name
    axis: str
    lower: float  # rad
    upper: float  # rad
    velocity: float  # rad/s (URDF)
    effort: float  # N·m
    group: str  # left_leg, right_leg, waist, left_arm, right_arm
    kp: float
    kd: float

    @property
    def key(self) -> str:
        return f"{self.name}.q"


def _j(name, mjcf, axis, lo, hi, vel, frc, group, kp, kd) -> Joint:
    return Joint(name, mjcf, axis, lo, hi, vel, frc, group, kp, kd)


# SDK order 0..28 (= LeRobot index = MJCF joint/actuator order).
JOINTS: tuple[Joint, ...] = (
    _j("kLeftHipPitch", "left_hip_pitch_joint", "y", -2.5307, 2.8798, 32, 88, "left_leg", 150, 2),
    _j("kLeftHipRoll", "left_hip_roll_joint", "x", -0.5236, 2.9671, 20, 139, "left_leg", 150, 2),
    _j("kLeftHipYaw", "left_hip_yaw_joint", "z", -2.7576, 2.7576, 32, 88, "left_leg", 150, 2),
    _j("kLeftKnee", "left_knee_joint", "y", -0.087267, 2.8798, 20, 139, "left_leg", 300, 4),
    _j("kLeftAnklePitch", "left_ankle_pitch_joint", "y", -0.87267, 0.5236, 37, 50, "left_leg", 40, 2),
    _j("kLeftAnkleRoll", "left_ankle_roll_joint", "x", -0.2618, 0.2618, 37, 50, "left_leg", 40, 2),
    _j("kRightHipPitch", "right_hip_pitch_joint", "y", -2.5307, 2.8798, 32, 88, "right_leg", 150, 2),
    _j("kRightHipRoll", "right_hip_roll_joint", "x", -2.9671, 0.5236, 20, 139, "right_leg", 150, 2),
    _j("kRightHipYaw", "right_hip_yaw_joint", "z", -2.7576, 2.7576, 32, 88, "right_leg", 150, 2),
    _j("kRightKnee", "right_knee_joint", "y", -0.087267, 2.8798, 20, 139, "right_leg", 300, 4),
    _j("kRightAnklePitch", "right_ankle_pitch_joint", "y", -0.87267, 0.5236, 37, 50, "right_leg", 40, 2),
    _j("kRightAnkleRoll", "right_ankle_roll_joint", "x", -0.2618, 0.2618, 37, 50, "right_leg", 40, 2),
    _j("kWaistYaw", "waist_yaw_joint", "z", -2.618, 2.618, 32, 88, "waist", 250, 5),
    _j("kWaistRoll", "waist_roll_joint", "x", -0.52, 0.52, 37, 50, "waist", 250, 5),
    _j("kWaistPitch", "waist_pitch_joint", "y", -0.52, 0.52, 37, 50, "waist", 250, 5),
    _j("kLeftShoulderPitch", "left_shoulder_pitch_joint", "y", -3.0892, 2.6704, 37, 25, "left_arm", 50, 3),
    _j("kLeftShoulderRoll", "left_shoulder_roll_joint", "x", -1.5882, 2.2515, 37, 25, "left_arm", 50, 3),
    _j("kLeftShoulderYaw", "left_shoulder_yaw_joint", "z", -2.618, 2.618, 37, 25, "left_arm", 80, 3),
    _j("kLeftElbow", "left_elbow_joint", "y", -1.0472, 2.0944, 37, 25, "left_arm", 80, 3),
    _j("kLeftWristRoll", "left_wrist_roll_joint", "x", -1.97222, 1.97222, 37, 25, "left_arm", 40, 1.5),
    _j("kLeftWristPitch", "left_wrist_pitch_joint", "y", -1.61443, 1.61443, 22, 5, "left_arm", 40, 1.5),
    _j("kLeftWristYaw", "left_wrist_yaw_joint", "z", -1.61443, 1.61443, 22, 5, "left_arm", 40, 1.5),
    _j("kRightShoulderPitch", "right_shoulder_pitch_joint", "y", -3.0892, 2.6704, 37, 25, "right_arm", 50, 3),
    _j("kRightShoulderRoll", "right_shoulder_roll_joint", "x", -2.2515, 1.5882, 37, 25, "right_arm", 50, 3),
    _j("kRightShoulderYaw", "right_shoulder_yaw_joint", "z", -2.618, 2.618, 37, 25, "right_arm", 80, 3),
    _j("kRightElbow", "right_elbow_joint", "y", -1.0472, 2.0944, 37, 25, "right_arm", 80, 3),
    _j("kRightWristRoll", "right_wrist_roll_joint", "x", -1.97222, 1.97222, 37, 25, "right_arm", 40, 1.5),
    _j("kRightWristPitch", "right_wrist_pitch_joint", "y", -1.61443, 1.61443, 22, 5, "right_arm", 40, 1.5),
    _j("kRightWristYaw", "right_wrist_yaw_joint", "z", -1.61443, 1.61443, 22, 5, "right_arm", 40, 1.5),
)
JOINT_BY_KEY: dict[str, Joint] = {j.key: j for j in JOINTS}


@dataclass(frozen=True)
class Command:
    """A non-joint action channel (the locomotion controller's velocity commands)."""

    key: str
    lower: float
    upper: float
    unit: str
    group: str = "locomotion"


# Velocity commands for the lower-body controller: vx = remote.ly, vy = -remote.lx, yaw = -remote.rx.
LOCOMOTION_COMMANDS: tuple[Command, ...] = (
    Command("loco.vx", -0.6, 0.6, "m/s"),
    Command("loco.vy", -0.4, 0.4, "m/s"),
    Command("loco.yaw_rate", -1.0, 1.0, "rad/s"),
)
COMMAND_BY_KEY: dict[str, Command] = {c.key: c for c in LOCOMOTION_COMMANDS}

_ARM_KEYS = [j.key for j in JOINTS if j.group in ("left_arm", "right_arm")]
_WAIST_KEYS = [j.key for j in JOINTS if j.group == "waist"]
_LOCO_KEYS = [c.key for c in LOCOMOTION_COMMANDS]

# Control modes: ordered action names. arms_only = 14 arm joints + 3 locomotion commands.
CONTROL_MODES: dict[str, tuple[str, ...]] = {
    "arms_only": tuple(_ARM_KEYS + _LOCO_KEYS),
    "upper_body": tuple(_WAIST_KEYS + _ARM_KEYS + _LOCO_KEYS),
    "whole_body": tuple(j.key for j in JOINTS),
}

# The robot's proprioceptive state is always the 29 joint positions in SDK order, as LeRobot's
# unitree_g1 robot records it, whatever the control mode.
STATE_NAMES: tuple[str, ...] = tuple(j.key for j in JOINTS)

# Stand pose (MJCF "stand" keyframe): straight legs, arms slightly forward, elbows bent.
STAND_POSE: dict[str, float] = {j.key: 0.0 for j in JOINTS} | {
    "kLeftShoulderPitch.q": 0.2,
    "kLeftShoulderRoll.q": 0.2,
    "kLeftElbow.q": 1.28,
    "kRightShoulderPitch.q": 0.2,
    "kRightShoulderRoll.q": -0.2,
    "kRightElbow.q": 1.28,
}


def body_group(name: str) -> str:
    """ "arms", "waist", "legs" or "locomotion" for a joint key or locomotion command."""
    if name in COMMAND_BY_KEY:
        return "locomotion"
    group = JOINT_BY_KEY[name].group
    return "arms" if group.endswith("_arm") else "legs" if group.endswith("_leg") else group


def action_names(control_mode: str) -> tuple[str, ...]:
    if control_mode not in CONTROL_MODES:
        raise ValueError(f"control_mode={control_mode!r} is not one of {sorted(CONTROL_MODES)}")
    return CONTROL_MODES[control_mode]


def limits(names: tuple[str, ...] | list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Lower/upper bounds (rad, m/s, rad/s) for a list of action or state names."""
    lo, hi = [], []
    for n in names:
        if n in JOINT_BY_KEY:
            lo.append(JOINT_BY_KEY[n].lower)
            hi.append(JOINT_BY_KEY[n].upper)
        elif n in COMMAND_BY_KEY:
            lo.append(COMMAND_BY_KEY[n].lower)
            hi.append(COMMAND_BY_KEY[n].upper)
        else:
            raise KeyError(
                f"{n!r} is neither a G1 joint key (e.g. 'kLeftElbow.q') nor a command {_LOCO_KEYS}"
            )
    return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)


def group_of(name: str) -> str:
    """Body group used for reports: arms, waist, legs or locomotion."""
    if name in COMMAND_BY_KEY:
        return "locomotion"
    g = JOINT_BY_KEY[name].group
    return {"left_arm": "arms", "right_arm": "arms", "waist": "waist"}.get(g, "legs")


def unit_of(name: str) -> str:
    return COMMAND_BY_KEY[name].unit if name in COMMAND_BY_KEY else "rad"

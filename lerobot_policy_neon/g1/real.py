"""The real G1 in Neon's layout: wraps LeRobot's `unitree_g1` robot.

Observations keep LeRobot's `<joint>.q` keys (so `lerobot-record` writes the keys Neon trains on);
the state of a locomotion command is the last command sent (the real robot has no base-velocity
sensor; the sim reports the measured velocity). Actions: joint targets are clamped to the joint
limits and rate-limited per tick; (vx, vy, yaw rate) are clamped and mapped onto the locomotion
controller's remote axes as LeRobot's GR00T/Holosoma controllers read them (vx = ly, vy = -lx,
yaw rate = -rx). NaN/inf or a missing key is refused with an error, never sent.
"""

from __future__ import annotations

import numpy as np
from lerobot.robots.robot import Robot

from .config_real import NeonG1Config
from .embodiment import COMMAND_BY_KEY, JOINT_BY_KEY, action_names, limits


class NeonG1(Robot):
    config_class = NeonG1Config
    name = "neon_g1"

    def __init__(self, config: NeonG1Config, robot: Robot | None = None):
        super().__init__(config)
        self.config = config
        self.names = action_names(config.control_mode)
        has_loco = any(n in COMMAND_BY_KEY for n in self.names)
        if has_loco and config.g1.controller is None:
            raise ValueError(
                f"control_mode={config.control_mode!r} sends locomotion commands: set "
                f"--robot.g1.controller (e.g. GrootLocomotionController)"
            )
        if config.control_mode == "upper_body" and config.g1.controller is not None:
            raise ValueError(
                "upper_body commands the waist, which LeRobot's locomotion controllers own; "
                "use arms_only with a controller, or whole_body without one"
            )
        if robot is None:  # the real robot (needs unitree_sdk2py and a reachable G1)
            from lerobot.robots.unitree_g1.unitree_g1 import UnitreeG1

            robot = UnitreeG1(config.g1)
        self.robot = robot
        self.lo, self.hi = limits(self.names)
        self._last = None
        self._cmd = dict.fromkeys(COMMAND_BY_KEY, 0.0)

    @property
    def cameras(self) -> dict:
        return getattr(self.robot, "cameras", {})

    @property
    def observation_features(self) -> dict:
        cams = {k: v for k, v in self.robot.observation_features.items() if isinstance(v, tuple)}
        return {**dict.fromkeys(self.names, float), **cams}

    @property
    def action_features(self) -> dict:
        return dict.fromkeys(self.names, float)

    @property
    def is_connected(self) -> bool:
        return self.robot.is_connected

    @property
    def is_calibrated(self) -> bool:
        return self.robot.is_calibrated

    def connect(self, calibrate: bool = True) -> None:
        self.robot.connect(calibrate)

    def calibrate(self) -> None:
        self.robot.calibrate()

    def configure(self) -> None:
        self.robot.configure()

    def get_observation(self) -> dict:
        raw = self.robot.get_observation()
        missing = [n for n in self.names if n in JOINT_BY_KEY and n not in raw]
        if missing:
            raise KeyError(f"the G1 observation lacks {missing}")
        obs = {n: float(raw[n]) if n in JOINT_BY_KEY else float(self._cmd[n]) for n in self.names}
        obs.update({k: v for k, v in raw.items() if k in self.cameras})
        if self._last is None:
            self._last = np.array([obs[n] for n in self.names])
        return obs

    def safe_targets(self, action: dict) -> np.ndarray:
        missing = [n for n in self.names if n not in action]
        if missing:
            raise KeyError(f"action lacks {missing} (control_mode {self.config.control_mode!r})")
        a = np.array([float(action[n]) for n in self.names])
        bad = [self.names[i] for i in np.flatnonzero(~np.isfinite(a))]
        if bad:
            raise ValueError(f"action has NaN/inf for {bad}: refused, nothing sent")
        a = np.clip(a, self.lo, self.hi)
        if self._last is not None:
            joint = np.array([n in JOINT_BY_KEY for n in self.names])
            step = np.clip(a - self._last, -self.config.max_joint_step, self.config.max_joint_step)
            a = np.where(joint, self._last + step, a)
        return a

    def send_action(self, action: dict) -> dict:
        a = self.safe_targets(action)
        out = {n: float(v) for n, v in zip(self.names, a, strict=True) if n in JOINT_BY_KEY}
        cmd = {n: float(v) for n, v in zip(self.names, a, strict=True) if n in COMMAND_BY_KEY}
        if cmd:
            out.update(
                {
                    "remote.ly": cmd["loco.vx"],
                    "remote.lx": -cmd["loco.vy"],
                    "remote.rx": -cmd["loco.yaw_rate"],
                    "remote.ry": 0.0,
                }
            )
            self._cmd.update(cmd)
        self.robot.send_action(out)
        self._last = a
        return {n: float(v) for n, v in zip(self.names, a, strict=True)}

    def disconnect(self) -> None:
        self.robot.disconnect()

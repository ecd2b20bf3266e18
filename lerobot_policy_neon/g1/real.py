"""The real G1 in Neon's layout: wraps LeRobot's `unitree_g1` robot.

Observations keep LeRobot's `<joint>.q` keys (so `lerobot-record` writes the keys Neon trains on);
the state of a locomotion command is the last command sent (the real robot has no base-velocity
sensor; the sim reports the measured velocity). Actions pass the safety layer (`g1/safety.py`:
joint and command limits, velocity and acceleration limits, NaN/inf or a missing name rejected and
held, a stalled policy held then damped by the watchdog, E-stop and IMU fall latches, every
intervention logged); (vx, vy, yaw rate) are then mapped onto the locomotion controller's remote
axes as LeRobot's GR00T/Holosoma controllers read them (vx = ly, vy = -lx, yaw rate = -rx).
"""

from __future__ import annotations

import numpy as np
from lerobot.robots.robot import Robot

from .config_real import NeonG1Config
from .embodiment import COMMAND_BY_KEY, JOINT_BY_KEY, action_names
from .safety import SafeActuator, tilt_from_quaternion

IMU_QUATERNION = ("imu.quat.w", "imu.quat.x", "imu.quat.y", "imu.quat.z")  # LeRobot unitree_g1 keys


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
        self._cmd = dict.fromkeys(COMMAND_BY_KEY, 0.0)
        self._tilt: float | None = None
        self._started = False
        self.actuator = SafeActuator(self.names, config.safety, self._send, tilt=lambda: self._tilt)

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
        if all(k in raw for k in IMU_QUATERNION):
            self._tilt = tilt_from_quaternion(*(float(raw[k]) for k in IMU_QUATERNION))
        if not self._started:  # the safety layer starts from where the robot is
            self.actuator.reset(np.array([obs[n] for n in self.names]))
            self._started = True
        return obs

    def estop(self) -> None:
        """Hold the arms, stop walking, until `reset_safety()`."""
        self.actuator.estop()

    def reset_safety(self) -> None:
        self.actuator.clear_latches()

    def send_action(self, action: dict) -> dict:
        """The command actually sent (after the safety layer), by name."""
        if not self._started:
            self.get_observation()
        a = self.actuator.submit(action)
        return {n: float(v) for n, v in zip(self.names, a, strict=True)}

    def _send(self, a: np.ndarray) -> None:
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

    def disconnect(self) -> None:
        self.actuator.close()
        self.robot.disconnect()

"""The neon_g1 wrapper over LeRobot's unitree_g1 robot. No G1 is reachable here, so the wrapped
robot is a fake transport that records what would be sent and returns canned joint states."""

import numpy as np
import pytest

from lerobot_policy_neon.g1.config_real import NeonG1Config
from lerobot_policy_neon.g1.embodiment import JOINTS, action_names
from lerobot_policy_neon.g1.real import NeonG1


class FakeUnitreeG1:
    """Stands in for lerobot.robots.unitree_g1.UnitreeG1 (same observation/action keys)."""

    is_connected = is_calibrated = True
    cameras = {"head": None}

    def __init__(self):
        self.sent = []
        self.imu = {}
        self.q = {f"{j.name}.q": 0.1 * i for i, j in enumerate(JOINTS)}

    @property
    def observation_features(self):
        return {**dict.fromkeys(self.q, float), "head": (48, 64, 3)}

    def get_observation(self):
        return {
            **self.imu,
            **self.q,
            **{k.replace(".q", ".dq"): 0.0 for k in self.q},
            "head": np.zeros((48, 64, 3), np.uint8),
        }

    def send_action(self, action):
        self.sent.append(dict(action))
        return action

    def connect(self, calibrate=True):
        pass

    def disconnect(self):
        pass


def robot(mode="arms_only", **kw):
    cfg = NeonG1Config(control_mode=mode, **kw)
    if mode == "whole_body":
        cfg.g1.controller = None
    fake = FakeUnitreeG1()
    return NeonG1(cfg, robot=fake), fake


def test_observation_in_control_mode_layout_with_lerobot_keys():
    r, fake = robot()
    obs = r.get_observation()
    names = action_names("arms_only")
    assert list(obs)[:17] == list(names) and obs["kLeftElbow.q"] == fake.q["kLeftElbow.q"]
    assert obs["loco.vx"] == 0.0 and obs["head"].shape == (48, 64, 3)
    assert set(r.observation_features) == {*names, "head"}


def test_locomotion_commands_map_to_remote_axes_through_the_safety_layer():
    r, fake = robot()
    obs = r.get_observation()
    action = {n: obs[n] for n in r.names}
    action.update({"loco.vx": 0.3, "loco.vy": 0.2, "loco.yaw_rate": -0.5})
    for _ in range(20):  # the command rate limit (2 m/s^2 at 50 Hz) reaches the target in 20 ticks
        r.send_action(action)
    sent = fake.sent[-1]
    assert (sent["remote.ly"], sent["remote.lx"], sent["remote.rx"], sent["remote.ry"]) == pytest.approx(
        (0.3, -0.2, 0.5, 0.0)
    )
    first = fake.sent[0]
    assert first["remote.ly"] == pytest.approx(0.04)  # one tick of the rate limit from standing still
    assert not any(k.startswith("kLeftHip") for k in sent)  # the controller owns the legs
    assert r.get_observation()["loco.vx"] == pytest.approx(0.3)
    r.disconnect()


def test_imu_tilt_latches_the_fall_hold():
    r, fake = robot()
    tilt = np.radians(60) / 2  # quaternion of a 60 deg roll
    fake.imu = {"imu.quat.w": np.cos(tilt), "imu.quat.x": np.sin(tilt), "imu.quat.y": 0.0, "imu.quat.z": 0.0}
    obs = r.get_observation()
    r.send_action({**{n: obs[n] for n in r.names}, "loco.vx": 0.5})
    assert r.actuator.layer.latched == "fall" and fake.sent[-1]["remote.ly"] == 0.0
    r.disconnect()


def test_whole_body_sends_every_joint_and_mode_checks():
    r, fake = robot("whole_body")
    obs = r.get_observation()
    r.send_action({n: obs[n] for n in r.names})
    assert set(fake.sent[-1]) == {f"{j.name}.q" for j in JOINTS}
    r.disconnect()
    with pytest.raises(ValueError, match="controller"):
        NeonG1(NeonG1Config(control_mode="upper_body"), robot=FakeUnitreeG1())
    cfg = NeonG1Config()
    cfg.g1.controller = None
    with pytest.raises(ValueError, match="locomotion"):
        NeonG1(cfg, robot=FakeUnitreeG1())


def test_registered_for_lerobot_cli():
    from lerobot.robots.config import RobotConfig

    assert RobotConfig.get_choice_class("neon_g1") is NeonG1Config

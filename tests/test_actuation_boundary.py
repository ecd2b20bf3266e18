"""Every LeRobot path to a robot goes through the one safety boundary (g1/safety.py): the real
`neon_g1` (on a fake transport: no G1 is reachable here) and the MuJoCo `neon_g1_sim`, each
driven through LeRobot's robot interface as lerobot-record / lerobot-rollout / robot_client do."""

import logging
import time

import numpy as np
import pytest
from test_real_g1 import FakeUnitreeG1

from lerobot_policy_neon.g1.config_real import NeonG1Config
from lerobot_policy_neon.g1.real import NeonG1
from lerobot_policy_neon.g1.safety import SafetyConfig


def _recorded(robot):
    """The commands the boundary hands to the robot's transport, as vectors in `names` order."""
    executed, send = [], robot.actuator.send
    robot.actuator.send = lambda cmd: (executed.append(cmd.copy()), send(cmd))
    return robot, lambda: executed


def _real():
    return _recorded(NeonG1(NeonG1Config(safety=SafetyConfig(fps=50, watchdog_s=0.1)), robot=FakeUnitreeG1()))


def _sim():
    from lerobot.robots.utils import make_robot_from_config

    from lerobot_policy_neon.sim.config_lerobot_robot import NeonG1SimConfig

    cfg = NeonG1SimConfig(task="reach", image_size=32, fps=20, safety=SafetyConfig(watchdog_s=0.1))
    robot = make_robot_from_config(cfg)  # as LeRobot's scripts build it
    robot.connect()
    return _recorded(robot)


PATHS = {"neon_g1": _real, "neon_g1_sim": _sim}


@pytest.fixture(params=sorted(PATHS))
def path(request, caplog):
    caplog.set_level(logging.WARNING, logger="neon.safety")
    robot, sent = PATHS[request.param]()
    yield robot, sent, caplog
    robot.disconnect()


def _vec(d, names):
    return np.array([d[n] for n in names])


def test_bad_actions_are_rejected_and_the_last_command_is_held(path):
    robot, sent, caplog = path
    obs = robot.get_observation()
    hold = {n: obs[n] for n in robot.names}
    first = robot.send_action(hold)
    nan = {**hold, "kLeftElbow.q": float("nan")}
    assert robot.send_action(nan) == pytest.approx(first)
    partial = dict(hold)
    del partial["kRightWristYaw.q"]
    assert robot.send_action(partial) == pytest.approx(first)
    assert robot.send_action({**hold, "kLeftElbow.q": "x"}) == pytest.approx(first)
    kinds = [i["kind"] for i in robot.actuator.interventions]
    assert kinds.count("rejected") == 3
    details = " ".join(i["detail"] for i in robot.actuator.interventions)
    assert "NaN" in details and "kRightWristYaw.q" in details
    assert all(np.isfinite(c).all() for c in sent())
    assert sum("rejected" in r.getMessage() for r in caplog.records) == 3  # each one logged


def test_targets_are_clamped_and_rate_limited(path):
    robot, sent, _ = path
    obs = robot.get_observation()
    layer = robot.actuator.layer
    start = layer.last.copy()  # the robot's pose, within the joint limits
    far = {**{n: obs[n] for n in robot.names}, "kLeftElbow.q": 9.0, "loco.vx": 5.0}
    out = [_vec(robot.send_action(far), robot.names) for _ in range(30)]
    steps = np.diff(np.vstack([start, *out]), axis=0)
    assert (np.abs(steps) <= layer.max_step + 1e-9).all()
    assert (out[-1] <= layer.hi + 1e-9).all() and out[-1][robot.names.index("loco.vx")] <= 0.6
    assert out[-1][robot.names.index("kLeftElbow.q")] > start[robot.names.index("kLeftElbow.q")]
    assert "clamped" in {i["kind"] for i in robot.actuator.interventions}
    assert len(sent()) == 30


def test_a_stalled_policy_is_held_then_damped(path):
    robot, sent, caplog = path
    obs = robot.get_observation()
    layer = robot.actuator.layer
    elbow = robot.names.index("kLeftElbow.q")
    target = {n: obs[n] for n in robot.names}
    target["kLeftElbow.q"] = float(layer.safe[elbow]) + 0.4
    for _ in range(40):
        robot.send_action(target)
    reached = sent()[-1][elbow]
    n_sent = len(sent())
    time.sleep(1.2)  # the policy stalls: nothing calls send_action
    ticks = sent()[n_sent:]
    assert len(ticks) >= 5, "the watchdog did not keep commanding the robot"
    assert ticks[0][elbow] == pytest.approx(reached, abs=1e-6)  # held first
    assert abs(ticks[-1][elbow] - layer.safe[elbow]) < abs(reached - layer.safe[elbow]) - 0.05  # then damped
    assert "watchdog" in {i["kind"] for i in robot.actuator.interventions}
    assert any("watchdog" in r.getMessage() for r in caplog.records)


def test_estop_latches_until_reset(path):
    robot, sent, _ = path
    obs = robot.get_observation()
    walk = {**{n: obs[n] for n in robot.names}, "loco.vx": 0.4}
    for _ in range(10):
        robot.send_action(walk)
    robot.estop()
    arms = [i for i, n in enumerate(robot.names) if not n.startswith("loco.")]
    out = [_vec(robot.send_action({**walk, "kLeftElbow.q": 0.0}), robot.names) for _ in range(20)]
    assert out[-1][robot.names.index("loco.vx")] == 0.0
    assert np.allclose(out[-1][arms], out[0][arms])  # the arms hold; the target is ignored
    assert "estop" in {i["kind"] for i in robot.actuator.interventions}
    robot.reset_safety()
    again = _vec(robot.send_action(walk), robot.names)
    assert again[robot.names.index("loco.vx")] > 0.0

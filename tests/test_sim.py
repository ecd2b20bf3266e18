import time

import mujoco
import numpy as np
import pytest

from lerobot_policy_neon.g1.embodiment import CONTROL_MODES, JOINTS, action_names, limits
from lerobot_policy_neon.g1.mjcf import ASSETS, build_model
from lerobot_policy_neon.sim.env import NeonG1Env
from lerobot_policy_neon.sim.expert import ScriptedExpert
from lerobot_policy_neon.sim.tasks import TASKS


def test_joint_table_matches_mjcf_and_lerobot_unitree_g1():
    from lerobot.robots.unitree_g1.g1_utils import G1_29_JointIndex

    assert [j.name for j in JOINTS] == [m.name for m in sorted(G1_29_JointIndex, key=int)]
    model = mujoco.MjModel.from_xml_path(str(ASSETS / "g1.xml"))
    hinges = [
        model.joint(i).name for i in range(model.njnt) if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
    ]
    assert hinges == [j.mjcf for j in JOINTS]
    assert [model.actuator(i).name for i in range(model.nu)] == [j.mjcf for j in JOINTS]
    for j in JOINTS:
        lo, hi = model.jnt_range[model.joint(j.mjcf).id]
        assert (lo, hi) == pytest.approx((j.lower, j.upper), abs=1e-4), j.name
    assert sum(model.body_mass) == pytest.approx(33.341, abs=0.01)


def test_control_modes_are_named_layouts():
    assert len(CONTROL_MODES["arms_only"]) == 17 and CONTROL_MODES["arms_only"][-3:] == (
        "loco.vx",
        "loco.vy",
        "loco.yaw_rate",
    )
    assert len(CONTROL_MODES["upper_body"]) == 20 and len(CONTROL_MODES["whole_body"]) == 29
    lo, hi = limits(action_names("whole_body"))
    assert (lo < hi).all()
    with pytest.raises(KeyError, match="kLeftFinger.q"):
        limits(["kLeftFinger.q"])


def test_mjcf_compiles_fast():
    t0 = time.perf_counter()
    build_model.__wrapped__("table", "floating")
    assert time.perf_counter() - t0 < 1.0


def _rollout(env, policy):
    obs, _ = env.reset(seed=3)
    for _ in range(env.task_obj.max_steps):
        obs, _, term, _, info = env.step(policy(env, obs))
        if term:
            break
    return info["is_success"]


@pytest.mark.parametrize("task", sorted(TASKS))
def test_expert_succeeds_and_holding_still_does_not(task):
    env = NeonG1Env(task=task, image_size=32)
    expert = ScriptedExpert(env.model, "arms_only", 0.1)

    def expert_policy(e, _obs):
        return expert.act(e.data, e.task_obj)

    def hold(e, obs):  # keep the current joints, no locomotion: the task must not succeed by itself
        return np.concatenate([obs["agent_pos"][:14], np.zeros(3)])

    obs, _ = env.reset(seed=3)
    expert.reset(env.data)
    assert _rollout(env, expert_policy)
    assert not _rollout(env, hold)


def test_observation_matches_space_and_bad_actions_are_rejected():
    env = NeonG1Env(task="push", image_size=48, eef_state=True)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["pixels"]["ego_view"].dtype == np.uint8 and obs["pixels"]["ego_view"].shape == (48, 48, 3)
    assert isinstance(env.task_description, str) and env.task_description
    with pytest.raises(ValueError, match=r"expected \(17,\)"):
        env.step(np.zeros(29))
    bad = np.zeros(17)
    bad[3] = np.nan
    with pytest.raises(ValueError, match="kLeftElbow.q"):
        env.step(bad)
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.std() > 1.0


def test_whole_body_refuses_locomotion_task_and_detects_falls():
    with pytest.raises(ValueError, match="locomotion"):
        NeonG1Env(task="walk_to", control_mode="whole_body")
    env = NeonG1Env(task="reach", control_mode="whole_body", image_size=32)
    obs, _ = env.reset(seed=0)
    target = obs["agent_pos"].copy()
    target[3] = target[9] = 2.5  # fold both knees: the robot collapses
    for _ in range(30):
        _, _, term, _, info = env.step(target)
        if term:
            break
    assert info["fell"] and not info["is_success"]


def test_walk_to_moves_the_base_from_commands():
    env = NeonG1Env(task="walk_to", image_size=32)
    obs, _ = env.reset(seed=0)
    cmd = np.concatenate([obs["agent_pos"][:14], [0.4, 0.0, 0.0]])
    for _ in range(10):
        obs, *_ = env.step(cmd)
    assert env.data.body("pelvis").xpos[0] > 0.3
    assert obs["agent_pos"][14] == pytest.approx(0.4, abs=0.05)  # measured vx in the state

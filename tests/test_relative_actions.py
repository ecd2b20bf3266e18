"""Relative end-effector actions: FK/IK round trip on expert trajectories, the LeRobot processor
steps (and their re-pairing after a checkpoint reload), the statistics command, and lerobot-train +
lerobot-eval with action_space=relative_eef."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from lerobot_policy_neon.g1.embodiment import action_names
from lerobot_policy_neon.g1.kinematics import SIDES, G1Kinematics
from lerobot_policy_neon.g1.relative_eef import RelativeEEF, relative_eef_names

NAMES = list(action_names("arms_only"))


@pytest.fixture(scope="module")
def expert_episode():
    """(states, actions, measured eef) of one scripted push episode in the sim."""
    from lerobot_policy_neon.sim.env import NeonG1Env
    from lerobot_policy_neon.sim.expert import ExpertActor

    env = NeonG1Env(task="push", image_size=32, eef_state=True)
    obs, _ = env.reset(seed=7)
    actor = ExpertActor(env)
    actor.reset(env)
    states, actions, eef = [], [], []
    for _ in range(env.task_obj.max_steps):
        a = actor.act(env, obs)
        states.append(obs["agent_pos"]), actions.append(a), eef.append(obs["robot_state"]["eef_state"])
        obs, _, done, _, _ = env.step(a)
        if done:
            break
    env.close()
    return np.array(states, np.float64), np.array(actions, np.float64), np.array(eef)


def test_fk_matches_the_sims_end_effector_state(expert_episode):
    states, _, eef = expert_episode
    kin = G1Kinematics(NAMES)
    # the first frame is exact; later ones differ by the waist's small sag under the arms (< 5 mm)
    assert np.abs(kin.eef_state(states[0]) - eef[0]).max() < 1e-5
    pos_cols = [0, 1, 2, 7, 8, 9]
    assert np.abs(kin.eef_state(states)[:, pos_cols] - eef[:, pos_cols]).max() < 5e-3


def test_relative_eef_round_trip_on_expert_chunks(expert_episode):
    states, actions, _ = expert_episode
    conv, kin = RelativeEEF(NAMES), G1Kinematics(NAMES)
    assert conv.names == relative_eef_names(NAMES) and len(conv.names) == 15
    worst_pos, worst_rot = 0.0, 0.0
    for t in range(0, len(actions) - 4, 3):
        chunk = actions[t : t + 8]
        rel = conv.to_relative(states[t], chunk)
        back = conv.to_absolute(states[t], rel)
        np.testing.assert_array_equal(back[:, 14:], chunk[:, 14:])  # locomotion columns pass through
        for k in range(len(chunk)):
            want, got = kin.fk(chunk[k]), kin.fk(back[k])
            for s in SIDES:
                worst_pos = max(worst_pos, np.linalg.norm(want[s][0] - got[s][0]))
                worst_rot = max(worst_rot, np.abs(want[s][1] - got[s][1]).max())
    assert worst_pos < 2e-3, worst_pos  # metres
    assert worst_rot < 2e-2, worst_rot  # rotation-matrix entries
    # a real motion is not the identity: the deltas are non-zero
    assert np.abs(conv.to_relative(states[0], actions[:8])[:, :12]).max() > 1e-3


def test_processor_steps_round_trip_and_repair_after_reload(tmp_path, expert_episode):
    from helpers import features, tiny_config
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_policy_neon.processor_eef import RELATIVE_EEF_STATS_KEY
    from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors

    states, actions, _ = expert_episode
    cfg = tiny_config(action_space="relative_eef")
    cfg.input_features, cfg.output_features = features()
    assert cfg.action_dim == 15
    zero = {"mean": torch.zeros(17), "std": torch.ones(17)}
    stats = {"observation.state": zero, "action": zero}
    with pytest.raises(ValueError, match="neon data eef-stats"):
        make_neon_pre_post_processors(cfg, stats)
    stats[RELATIVE_EEF_STATS_KEY] = {"mean": torch.zeros(15), "std": torch.ones(15)}
    pre, post = make_neon_pre_post_processors(cfg, stats)
    pre.save_pretrained(tmp_path), post.save_pretrained(tmp_path)
    pre, post = make_pre_post_processors(cfg, pretrained_path=str(tmp_path))  # LeRobot's loader
    batch = {
        "observation.state": torch.tensor(states[[0, 5]], dtype=torch.float32),
        "observation.images.ego_view": torch.zeros(2, 3, 64, 64),
        "action": torch.tensor(np.stack([actions[0:6], actions[5:11]]), dtype=torch.float32),
        "task": ["push the block", "push the block"],
    }
    rel = pre(batch)["action"]
    assert rel.shape == (2, 6, 15)
    back = post(rel)
    assert back.shape == (2, 6, 17)
    kin = G1Kinematics(NAMES)  # the hands land where the recorded targets put them (7-DoF arms:
    for b in range(2):  # the joint values themselves may differ in the null space)
        for k in range(6):
            want, got = kin.fk(batch["action"][b, k].numpy()), kin.fk(back[b, k].numpy())
            assert max(np.linalg.norm(want[s][0] - got[s][0]) for s in SIDES) < 2e-3


def test_config_errors_name_the_field():
    from helpers import tiny_config

    with pytest.raises(ValueError, match="action_space"):
        tiny_config(action_space="cartesian")
    with pytest.raises(ValueError, match="use_relative_actions"):
        tiny_config(action_space="relative_eef", use_relative_actions=True)


@pytest.mark.slow
def test_lerobot_train_and_eval_with_relative_eef_actions(tmp_path):
    from helpers import run_cli, tiny_train_args

    from lerobot_policy_neon.sim.record import record_expert

    data = tmp_path / "data"
    record_expert(data, "push", 3, image_size=64, progress=False, repo_id="neon/eef")
    run_cli("neon", ["data", "eef-stats", str(data)])
    stats = json.loads((data / "meta" / "stats.json").read_text())
    assert len(stats["action.relative_eef"]["std"]) == 15 and "action" in stats  # LeRobot's kept
    run_cli(
        "lerobot-train",
        tiny_train_args(data, "neon/eef", tmp_path / "train", "--policy.action_space=relative_eef", steps=4),
    )
    ckpt = tmp_path / "train/checkpoints/last/pretrained_model"
    run_cli(
        "lerobot-eval",
        [
            f"--policy.path={ckpt}", "--env.type=neon_g1", "--env.task=push", "--env.image_size=64",
            "--eval.n_episodes=1", "--eval.batch_size=1", "--policy.device=cpu",
            f"--output_dir={tmp_path / 'eval'}",
        ],
    )  # fmt: skip
    assert json.loads((tmp_path / "eval/eval_info.json").read_text())["overall"]["n_episodes"] == 1


@pytest.mark.slow
def test_lerobot_train_with_joint_relative_actions_and_lerobots_relative_stats(tmp_path):
    """LeRobot's joint-space path (use_relative_actions): relative statistics from LeRobot's own
    `lerobot-edit-dataset recompute_stats --operation.relative_action true`, then lerobot-train on
    Neon's state history (B, n_obs_frames, A) and lerobot-eval of the checkpoint."""
    from helpers import run_cli, tiny_train_args

    from lerobot_policy_neon.sim.record import record_expert

    data = tmp_path / "data"
    record_expert(data, "push", 3, image_size=64, progress=False, repo_id="neon/rel")  # 10+ frames each
    before = json.loads((data / "meta" / "stats.json").read_text())["action"]["mean"]
    run_cli(
        "lerobot-edit-dataset",
        [
            "--repo_id=neon/rel", f"--root={data}", f"--new_root={data}", "--operation.type=recompute_stats",
            "--operation.overwrite=true",
            "--operation.relative_action=true", "--operation.chunk_size=8",
            "--operation.relative_exclude_joints=['loco.']", "--push_to_hub=false",
        ],
    )  # fmt: skip
    after = json.loads((data / "meta" / "stats.json").read_text())["action"]["mean"]
    before, after = np.array(before), np.array(after)
    assert np.abs(after[:14] - before[:14]).max() > 0.05  # arm columns: now action - state
    np.testing.assert_allclose(after[14:], before[14:], atol=1e-6)  # loco.* stays absolute
    run_cli(
        "lerobot-train",
        tiny_train_args(data, "neon/rel", tmp_path / "train", "--policy.use_relative_actions=true", steps=4),
    )
    ckpt = tmp_path / "train/checkpoints/last/pretrained_model"
    pre = json.loads((ckpt / "policy_preprocessor.json").read_text())
    assert any(
        s.get("registry_name") == "relative_actions_processor" and s["config"]["enabled"]
        for s in pre["steps"]
    )
    run_cli(
        "lerobot-eval",
        [
            f"--policy.path={ckpt}", "--env.type=neon_g1", "--env.task=push", "--env.image_size=64",
            "--eval.n_episodes=1", "--eval.batch_size=1", "--policy.device=cpu",
            f"--output_dir={tmp_path / 'eval'}",
        ],
    )  # fmt: skip
    assert json.loads((tmp_path / "eval/eval_info.json").read_text())["overall"]["n_episodes"] == 1

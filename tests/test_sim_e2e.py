"""Sim data -> lerobot-train -> lerobot-eval, all through the real LeRobot CLIs (subprocess)."""

import json

import numpy as np
import pytest
import torch
from helpers import run_cli, tiny_train_args
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_policy_neon.data.checks import check_dataset
from lerobot_policy_neon.sim.env import NeonG1Env
from lerobot_policy_neon.sim.record import record_expert

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def reach_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim") / "reach"
    counts = record_expert(root, "reach", 6, image_size=64, seed=0, progress=False)
    assert counts["episodes"] == 6
    return root


def test_recorded_dataset_has_unitree_g1_keys(reach_dataset):
    ds = LeRobotDataset("neon/sim_reach", root=reach_dataset, video_backend="pyav")
    names = ds.meta.features["observation.state"]["names"]
    assert names[0] == "kLeftShoulderPitch.q" and names[-3:] == ["loco.vx", "loco.vy", "loco.yaw_rate"]
    assert ds.meta.features["action"]["names"] == names
    assert "observation.images.ego_view" in ds.meta.video_keys and ds.num_episodes == 6
    assert isinstance(ds[0]["task"], str) and "hand" in ds[0]["task"]


@pytest.mark.parametrize("head", ["golf", "flow"])
def test_lerobot_eval_runs_a_neon_checkpoint_in_the_sim(reach_dataset, tmp_path, head):
    run_cli(
        "lerobot-train",
        tiny_train_args(reach_dataset, "neon/sim_reach", tmp_path / "train", f"--policy.head_type={head}"),
    )
    ckpt = tmp_path / "train" / "checkpoints" / "last" / "pretrained_model"
    out = tmp_path / "eval"
    run_cli(
        "lerobot-eval",
        [
            f"--policy.path={ckpt}",
            "--env.type=neon_g1",
            "--env.task=reach",
            "--env.image_size=64",
            "--eval.n_episodes=2",
            "--eval.batch_size=2",
            f"--output_dir={out}",
            "--policy.device=cpu",
        ],
    )
    assert json.loads((ckpt / "config.json").read_text())["head_type"] == head
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2 and 0.0 <= info["overall"]["pc_success"] <= 100.0
    videos = list((out / "videos").rglob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_lerobot_record_with_sim_robot_and_expert_teleop_trains(tmp_path):
    root = tmp_path / "rec"
    run_cli(
        "lerobot-record",
        [
            "--robot.type=neon_g1_sim",
            "--robot.task=push",
            "--robot.image_size=64",
            "--teleop.type=neon_g1_expert",
            "--dataset.repo_id=neon/rec_push",
            f"--dataset.root={root}",
            "--dataset.num_episodes=2",
            "--dataset.single_task=push the block into the white circle",
            "--dataset.episode_time_s=3",
            "--dataset.reset_time_s=0",
            "--robot.episode_time_s=3",
            "--robot.reset_time_s=0",
            "--dataset.fps=10",
            "--dataset.push_to_hub=false",
            "--display_data=false",
        ],
    )
    ds = LeRobotDataset("neon/rec_push", root=root, video_backend="pyav")
    # lerobot-record runs on the wall clock (3 s at 10 fps = 30 frames an episode when it keeps pace):
    # a loaded machine records fewer, so only a loop that barely ran fails here
    assert ds.num_episodes == 2 and ds.num_frames >= 20
    # one trial per episode: each starts on its own fresh scene, nothing resets inside one
    env = NeonG1Env(task="push", image_size=64)
    for ep in (0, 1):
        first = ds[int(ds.meta.episodes["dataset_from_index"][ep])]["observation.state"].numpy()
        np.testing.assert_allclose(first, env.reset(seed=ep)[0]["agent_pos"], atol=1e-5)
    report = check_dataset(root, decode_videos=False, progress=False)
    assert report["checks_run"]["state_jump"] == 2
    assert not [f for f in report["findings"] if f["check"] == "state_jump"]
    assert ds.meta.features["action"]["names"][3] == "kLeftElbow.q"
    actions = torch.stack([ds[i]["action"] for i in range(0, ds.num_frames, 5)])
    assert actions[:, :14].std(0).max() > 0.01  # the expert moved the arms
    run_cli("lerobot-train", tiny_train_args(root, "neon/rec_push", tmp_path / "train"))
    assert (
        tmp_path / "train" / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors"
    ).is_file()

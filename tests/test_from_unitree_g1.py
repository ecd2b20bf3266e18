"""A recording in the layout of LeRobot's real `unitree_g1` robot (29 `.q` state; 14 arm `.q` +
remote axes action; made here, since no G1 is reachable) converts to Neon's layout by name."""

import numpy as np
import pytest
import torch
from helpers import run_cli, tiny_train_args
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_policy_neon.g1.embodiment import JOINTS

ARM = [f"{j.name}.q" for j in JOINTS if j.group.endswith("_arm")]
REMOTE = ["remote.lx", "remote.ly", "remote.rx", "remote.ry"]


@pytest.fixture(scope="module")
def unitree_recording(tmp_path_factory):
    root = tmp_path_factory.mktemp("g1raw") / "raw"
    state_names = [f"{j.name}.q" for j in JOINTS]
    ds = LeRobotDataset.create(
        repo_id="me/g1_raw",
        fps=10,
        root=root,
        robot_type="unitree_g1",
        use_videos=True,
        features={
            "observation.images.head": {
                "dtype": "video",
                "shape": (48, 48, 3),
                "names": ["height", "width", "channels"],
            },
            "observation.state": {"dtype": "float32", "shape": (29,), "names": state_names},
            "action": {"dtype": "float32", "shape": (18,), "names": ARM + REMOTE},
        },
    )
    rng = np.random.default_rng(0)
    for _ in range(2):
        for t in range(12):
            ds.add_frame(
                {
                    "observation.images.head": rng.integers(0, 255, (48, 48, 3), dtype=np.uint8),
                    "observation.state": np.arange(29, dtype=np.float32) / 10 + t,
                    "action": np.concatenate(
                        [
                            np.full(14, 0.5 + t, np.float32),
                            np.array([0.1, 0.2, 0.3, 0.0], np.float32) * (t + 1),
                        ]
                    ),
                    "task": "wave",
                }
            )
        ds.save_episode()
    ds.finalize()
    return root


def test_convert_maps_by_name_and_trains(unitree_recording, tmp_path):
    out = tmp_path / "neon"
    run_cli(
        "neon",
        [
            "data",
            "from-unitree-g1",
            str(unitree_recording),
            "--repo-id",
            "me/g1_raw",
            "--out",
            str(out),
            "--out-repo-id",
            "me/g1_neon",
        ],
    )
    ds = LeRobotDataset("me/g1_neon", root=out, video_backend="pyav")
    names = ds.meta.features["action"]["names"]
    assert names == ds.meta.features["observation.state"]["names"] and names[-3:] == [
        "loco.vx",
        "loco.vy",
        "loco.yaw_rate",
    ]
    f = ds[3]  # episode 0, t = 3
    elbow = names.index("kLeftElbow.q")
    assert f["observation.state"][elbow] == pytest.approx(18 / 10 + 3)  # kLeftElbow is SDK index 18
    assert f["action"][elbow] == pytest.approx(3.5)
    torch.testing.assert_close(
        f["action"][-3:], torch.tensor([0.2, -0.1, -0.3]) * 4
    )  # vx=ly, vy=-lx, yaw=-rx
    torch.testing.assert_close(
        f["observation.state"][-3:], torch.tensor([0.2, -0.1, -0.3]) * 3
    )  # command in force
    assert ds[12]["observation.state"][-3:].abs().sum() == 0  # a new episode starts with no command
    run_cli("lerobot-train", tiny_train_args(out, "me/g1_neon", tmp_path / "train", steps=1, image=48))


def test_missing_names_are_reported(unitree_recording, tmp_path):
    from lerobot_policy_neon.data.from_unitree_g1 import convert_unitree_g1_dataset

    with pytest.raises(KeyError, match="kWaistYaw.q"):
        convert_unitree_g1_dataset(unitree_recording, "me/g1_raw", tmp_path / "x", control_mode="upper_body")

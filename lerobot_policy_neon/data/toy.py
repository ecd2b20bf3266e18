"""A small learnable G1-shaped LeRobot v3 dataset, for tests and for checking a training set-up.

Each episode shows a bright square moving on a dark background (the ego camera); the action is a
fixed linear function of the square's position plus a pull towards the current state, so a policy
must use both the image and the proprioception to beat the constant-mean predictor.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..g1.embodiment import CONTROL_MODES

CAMERA = "observation.images.ego_view"


def toy_features(control_mode: str, image_size: int) -> dict:
    names = list(CONTROL_MODES[control_mode])
    return {
        CAMERA: {
            "dtype": "video",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {"dtype": "float32", "shape": (len(names),), "names": names},
        "action": {"dtype": "float32", "shape": (len(names),), "names": names},
    }


def render_square(x: float, y: float, size: int) -> np.ndarray:
    img = np.full((size, size, 3), 20, dtype=np.uint8)
    s = max(3, size // 6)
    cx, cy = int(x * (size - s)), int(y * (size - s))
    img[cy : cy + s, cx : cx + s] = (240, 200, 60)
    return img


def toy_action_matrix(dim: int) -> np.ndarray:
    return np.random.default_rng(1234).normal(0.0, 0.5, size=(dim, 2))


def make_toy_dataset(
    root: str | Path,
    *,
    n_episodes: int = 8,
    episode_len: int = 40,
    image_size: int = 64,
    control_mode: str = "arms_only",
    fps: int = 10,
    seed: int = 0,
    repo_id: str = "neon/toy_g1",
):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    feats = toy_features(control_mode, image_size)
    dim = feats["action"]["shape"][0]
    a_mat = toy_action_matrix(dim)
    rng = np.random.default_rng(seed)
    ds = LeRobotDataset.create(
        repo_id=repo_id, fps=fps, features=feats, root=root, robot_type="unitree_g1", use_videos=True
    )
    for _ in range(n_episodes):
        pos = rng.uniform(0.1, 0.9, size=2)
        vel = rng.uniform(-0.02, 0.02, size=2)
        state = rng.normal(0.0, 0.3, size=dim)
        for _t in range(episode_len):
            pos = np.clip(pos + vel, 0.0, 1.0)
            action = a_mat @ (pos - 0.5) * 2.0 + 0.5 * state
            ds.add_frame(
                {
                    CAMERA: render_square(*pos, image_size),
                    "observation.state": state.astype(np.float32),
                    "action": action.astype(np.float32),
                    "task": "follow the square",
                }
            )
            state = state + 0.3 * (action - state)
        ds.save_episode()
    ds.finalize()
    return ds

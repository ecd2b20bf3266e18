"""Shared fixtures. No network: small pretrained weights come from ../shared/offline when present
(the standard TORCH_HOME / HF_HUB_CACHE caches); everything else is a tiny twin built in code."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

OFFLINE = Path(__file__).resolve().parents[1].parent / "shared" / "offline"
if OFFLINE.is_dir():
    os.environ.setdefault("TORCH_HOME", str(OFFLINE / "torch"))
    os.environ.setdefault("HF_HUB_CACHE", str(OFFLINE / "hf" / "hub"))
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("WANDB_MODE", "disabled")

torch.set_num_threads(1)


def have_pretrained_cpu_weights() -> bool:
    """MobileNetV2 ImageNet weights + MiniLM in the standard caches (a user without them downloads)."""
    torch_home = Path(os.environ.get("TORCH_HOME", Path.home() / ".cache" / "torch"))
    return (torch_home / "hub" / "checkpoints" / "mobilenet_v2-b0353104.pth").is_file()


@pytest.fixture(scope="session")
def toy_dataset(tmp_path_factory) -> Path:
    from lerobot_policy_neon.data.toy import make_toy_dataset

    root = tmp_path_factory.mktemp("toy") / "toy_g1"
    make_toy_dataset(root, n_episodes=6, episode_len=30, image_size=64, seed=0)
    return root


@pytest.fixture(scope="session")
def toy_dataset_test(tmp_path_factory) -> Path:
    from lerobot_policy_neon.data.toy import make_toy_dataset

    root = tmp_path_factory.mktemp("toy_test") / "toy_g1_test"
    make_toy_dataset(root, n_episodes=3, episode_len=30, image_size=64, seed=1, repo_id="neon/toy_g1_test")
    return root

"""Shared fixtures. No network needed: small pretrained weights come from ../shared/offline when
present (the standard TORCH_HOME / HF_HUB_CACHE caches; elsewhere they download into those caches
where a hub is reachable); everything else is a tiny twin built in code."""

from __future__ import annotations

import functools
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


NO_CPU_WEIGHTS = (
    "the CPU preset's pretrained weights (MobileNetV2 ImageNet, MiniLM) are neither in the local caches "
    "($TORCH_HOME, $HF_HUB_CACHE) nor downloadable from here (no model hub reachable): point the caches "
    "at a populated copy (make does so for ../shared/offline), or run once with internet"
)


@functools.cache
def have_pretrained_cpu_weights() -> bool:
    """MobileNetV2 ImageNet weights and MiniLM through their public loaders: read from the standard
    caches, downloaded into them where a hub is reachable. False only when neither works."""
    import torchvision
    from huggingface_hub import snapshot_download

    try:
        torchvision.models.MobileNet_V2_Weights.IMAGENET1K_V1.get_state_dict(progress=False)
        snapshot_download("sentence-transformers/all-MiniLM-L6-v2")
    except Exception:  # noqa: BLE001 - any failure to fetch means the weights are absent here
        return False
    return True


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


GR1_GROOT = Path(__file__).resolve().parents[1].parent / "shared" / "datasets" / "gr1_pick_n_place_groot_v2"


@pytest.fixture(scope="session")
def gr1_groot() -> Path:
    """The real GR00T sample (GR-1 humanoid, 5 episodes) from ../shared, read-only."""
    if not (GR1_GROOT / "meta" / "modality.json").is_file():
        pytest.skip(
            f"the GR00T-Dreams GR-1 sample (Apache-2.0, GR00T-Dreams demo_data) is not at {GR1_GROOT}: "
            f"it is read from ../shared beside the checkout, never copied into the repo"
        )
    return GR1_GROOT


@pytest.fixture(scope="session")
def sim_reach_small(tmp_path_factory) -> Path:
    """Three scripted-expert reach episodes from the sim, as LeRobot v3 (64 px)."""
    from lerobot_policy_neon.sim.record import record_expert

    root = tmp_path_factory.mktemp("sim") / "sim_reach_small"
    record_expert(root, "reach", 3, image_size=64, seed=0, progress=False)
    return root

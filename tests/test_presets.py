"""Every preset in configs/ parses with LeRobot's own config loader and builds a policy (its
backbone swapped for the tiny twin of the same family) that runs a training step; the CPU preset
`make demo` uses also trains through the real `lerobot-train --config_path` CLI."""

import json
from pathlib import Path

import draccus
import pytest
import torch
from helpers import run_cli
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_policy_neon.data.feature_cache import fill_features
from lerobot_policy_neon.data.toy import make_toy_dataset
from lerobot_policy_neon.model.backbones import TINY
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
PRESETS = sorted(CONFIGS.glob("*.json"))
FAMILY_OF = {
    "torchvision:": "torchvision",
    "Qwen/Qwen2.5-Omni": "qwen2_5_omni",
    "nvidia/Cosmos-Reason2": "qwen3_vl",
}
TWIN_OF = {family: twin for twin, family in TINY.items()}
PROMISED = {
    "edge_3b",
    "default_arms_only",
    "default_wholebody",
    "cosmos_physics",
    "large_arms",
    "large_cosmos",
    "large_wholebody",
    "cpu_demo",
    "cpu_narrow",
    "cpu_language",
    "g1_omnimodal",
}


def twin_of(backbone: str) -> str:
    return TWIN_OF[next(f for prefix, f in FAMILY_OF.items() if backbone.startswith(prefix))]


@pytest.fixture(scope="module")
def toy_whole_body(tmp_path_factory):
    root = tmp_path_factory.mktemp("toy_wb") / "toy"
    make_toy_dataset(
        root, n_episodes=2, episode_len=20, image_size=64, control_mode="whole_body", repo_id="neon/toy_g1_wb"
    )
    return root


def test_the_promised_presets_exist():
    assert PROMISED <= {p.stem for p in PRESETS}


@pytest.mark.parametrize("preset", PRESETS, ids=[p.stem for p in PRESETS])
def test_preset_parses_and_its_twin_trains_a_step(preset, toy_dataset, toy_whole_body):
    raw = json.loads(preset.read_text())
    twin = twin_of(raw["policy"]["backbone"])
    whole = raw["policy"]["control_mode"] == "whole_body"
    root, repo = (toy_whole_body, "neon/toy_g1_wb") if whole else (toy_dataset, "neon/toy_g1")
    cfg = draccus.parse(
        TrainPipelineConfig,
        config_path=str(preset),
        args=[
            f"--policy.backbone={twin}",
            "--policy.image_size=56",
            "--policy.device=cpu",
            "--policy.backbone_dtype=float32",
            f"--dataset.repo_id={repo}",
            f"--dataset.root={root}",
        ],
    )
    policy_cfg = cfg.policy
    assert policy_cfg.type == "neon" and policy_cfg.control_mode == raw["policy"]["control_mode"]
    for key, value in raw["policy"].items():  # everything else came through as written
        if key not in ("type", "backbone", "image_size", "device", "backbone_dtype"):
            assert getattr(policy_cfg, key) == value, key
    ds = LeRobotDataset(
        repo,
        root=root,
        video_backend="pyav",
        delta_timestamps={
            "action": [i / 10 for i in range(policy_cfg.chunk_size)],
            "observation.images.ego_view": [-i / 10 for i in range(3, -1, -1)],
        },
    )
    fill_features(policy_cfg, ds.meta)
    torch.manual_seed(0)
    policy = NeonPolicy(policy_cfg, dataset_meta=ds.meta)
    pre, _ = make_neon_pre_post_processors(policy_cfg, ds.meta.stats)
    batch = pre(next(iter(torch.utils.data.DataLoader(ds, batch_size=2))))
    opt = policy_cfg.get_optimizer_preset().build(policy.get_optim_params())
    loss, _ = policy(batch)
    loss.backward()
    opt.step()
    assert torch.isfinite(loss)
    if (
        raw["policy"].get("hidden_dim") == 1024
    ):  # the large presets: ~44M-parameter heads on the real backbone
        assert 35e6 < policy.trainable_parameters() < 50e6


@pytest.mark.slow
def test_cpu_demo_preset_trains_through_lerobot_train(toy_dataset, tmp_path):
    preset = CONFIGS / "cpu_demo.json"
    run_cli(
        "lerobot-train",
        [
            f"--config_path={preset}",
            "--dataset.repo_id=neon/toy_g1",
            f"--dataset.root={toy_dataset}",
            "--policy.backbone=tiny:torchvision",
            "--policy.image_size=64",
            "--steps=1",
            "--save_freq=1",
            f"--output_dir={tmp_path / 'run'}",
            "--num_workers=0",
        ],
    )
    saved = json.loads(
        (tmp_path / "run" / "checkpoints" / "000001" / "pretrained_model" / "config.json").read_text()
    )
    assert saved["control_mode"] == "arms_only" and saved["n_obs_frames"] == 4

"""The real `lerobot-train` CLI trains, checkpoints and resumes a Neon policy (subprocess)."""

import json

import pytest
import torch
from helpers import run_cli

from lerobot_policy_neon.evaluation.checkpoint import load_policy

pytestmark = pytest.mark.slow


def train_args(root, out, steps, *extra):
    return [
        "--dataset.repo_id=neon/toy_g1",
        f"--dataset.root={root}",
        "--dataset.video_backend=pyav",
        "--policy.push_to_hub=false",
        f"--steps={steps}",
        "--batch_size=4",
        f"--save_freq={steps}",
        "--log_freq=1",
        f"--output_dir={out}",
        "--num_workers=0",
        "--wandb.enable=false",
        *extra,
    ]


@pytest.mark.parametrize("backbone", ["tiny:torchvision", "tiny:qwen2_5_vl"])
def test_train_save_and_continue_from_checkpoint(toy_dataset, tmp_path, backbone):
    out = tmp_path / "run"
    run_cli(
        "lerobot-train",
        train_args(
            toy_dataset,
            out,
            3,
            "--policy.type=neon",
            f"--policy.backbone={backbone}",
            "--policy.image_size=56",
            "--policy.hidden_dim=64",
            "--policy.n_heads=4",
            "--policy.device=cpu",
        ),
    )
    ckpt = out / "checkpoints" / "000003" / "pretrained_model"
    for f in ("config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert (ckpt / f).is_file(), f
    assert json.loads((ckpt / "config.json").read_text())["backbone"] == backbone
    assert (ckpt / "backbone_processor").is_dir()  # the twin's code-built tokenizer/processor travels along

    # fine-tune from the checkpoint, and resume the interrupted run where it stopped
    run_cli("lerobot-train", train_args(toy_dataset, tmp_path / "ft", 2, f"--policy.path={ckpt}"))
    assert (tmp_path / "ft" / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors").is_file()
    proc = run_cli(
        "lerobot-train", [f"--config_path={ckpt / 'train_config.json'}", "--resume=true", "--steps=5"]
    )
    assert "step:5" in proc.stdout + proc.stderr
    assert (out / "checkpoints" / "000005").is_dir()

    policy, pre, post = load_policy(ckpt)
    obs = {
        "observation.images.ego_view": torch.rand(3, 64, 64),
        "observation.state": torch.zeros(17),
        "task": "follow the square",
    }
    a1 = post(policy.predict_action_chunk(pre(dict(obs))))
    policy2, pre2, post2 = load_policy(ckpt)
    a2 = post2(policy2.predict_action_chunk(pre2(dict(obs))))
    assert a1.shape == (1, 16, 17) and torch.equal(a1, a2)


@pytest.mark.parametrize("backbone", ["tiny:qwen3_vl", "tiny:qwen2_5_omni", "tiny:smolvlm"])
def test_each_video_backbone_family_trains(toy_dataset, tmp_path, backbone):
    out = tmp_path / "run"
    proc = run_cli(
        "lerobot-train",
        train_args(
            toy_dataset,
            out,
            2,
            "--policy.type=neon",
            f"--policy.backbone={backbone}",
            "--policy.image_size=56",
            "--policy.hidden_dim=64",
            "--policy.n_heads=4",
            "--policy.device=cpu",
        ),
    )
    assert "step:2" in proc.stdout + proc.stderr
    policy, pre, post = load_policy(out / "checkpoints" / "last" / "pretrained_model")
    assert policy.model.backbone.family == backbone.removeprefix("tiny:")
    obs = {
        "observation.images.ego_view": torch.rand(3, 64, 64),
        "observation.state": torch.zeros(17),
        "task": "go",
    }
    assert post(policy.predict_action_chunk(pre(obs))).shape == (1, 16, 17)

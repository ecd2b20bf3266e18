"""`make demo`: the main job on its embedded default.

Until the G1 simulation lands, the demo trains the CPU preset (frozen pretrained MobileNetV2 +
MiniLM) with `lerobot-train` on a small generated dataset and reports its held-out action error
against the constant-mean predictor.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path


def _lerobot_train(args: list[str]) -> None:
    exe = Path(sys.executable).with_name("lerobot-train")
    cmd = [str(exe), *args]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def run_demo(out: str, steps: int | None = None, extra: list[str] | None = None) -> int:
    from .data.toy import make_toy_dataset
    from .evaluation.toy_eval import heldout_error

    out_dir = Path(out)
    train_root, test_root, run_dir = out_dir / "toy_train", out_dir / "toy_test", out_dir / "train"
    for p in (train_root, test_root, run_dir):
        shutil.rmtree(p, ignore_errors=True)
    print("[1/3] generating a small G1-shaped dataset", flush=True)
    make_toy_dataset(train_root, n_episodes=12, image_size=96, seed=0)
    make_toy_dataset(test_root, n_episodes=4, image_size=96, seed=1, repo_id="neon/toy_g1_test")
    print("[2/3] training the CPU preset with lerobot-train", flush=True)
    _lerobot_train(
        [
            "--policy.type=neon",
            "--policy.backbone=torchvision:mobilenet_v2",
            "--policy.image_size=96",
            "--policy.push_to_hub=false",
            "--policy.device=cpu",
            "--policy.scheduler_warmup_steps=50",
            "--dataset.repo_id=neon/toy_g1",
            f"--dataset.root={train_root}",
            "--dataset.video_backend=pyav",
            f"--steps={steps or 400}",
            "--batch_size=16",
            "--num_workers=1",
            "--log_freq=50",
            f"--save_freq={steps or 400}",
            f"--output_dir={run_dir}",
            "--wandb.enable=false",
            *(extra or []),
        ]
    )
    ckpt = run_dir / "checkpoints" / "last" / "pretrained_model"
    print("[3/3] held-out evaluation", flush=True)
    report = heldout_error(ckpt, test_root, repo_id="neon/toy_g1_test")
    print(json.dumps(report, indent=2))
    print(f"checkpoint: {ckpt}")
    return 0

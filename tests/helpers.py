"""Small builders shared by tests."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_policy_neon.configuration_neon import NeonConfig

CAM = "observation.images.ego_view"


def features(state_dim: int = 17, action_dim: int = 17, image: int = 64, cams=(CAM,)):
    inp = {c: PolicyFeature(FeatureType.VISUAL, (3, image, image)) for c in cams}
    inp["observation.state"] = PolicyFeature(FeatureType.STATE, (state_dim,))
    return inp, {"action": PolicyFeature(FeatureType.ACTION, (action_dim,))}


def tiny_config(backbone: str = "tiny:torchvision", **kw) -> NeonConfig:
    inp, out = features()
    kw.setdefault("image_size", 64)
    kw.setdefault("hidden_dim", 64)
    kw.setdefault("n_heads", 4)
    return NeonConfig(backbone=backbone, device="cpu", input_features=inp, output_features=out, **kw)


def live_batch(b: int = 2, image: int = 64, state_dim: int = 17, seed: int = 0, cams=(CAM,)):
    g = torch.Generator().manual_seed(seed)
    batch = {c: torch.rand(b, 3, image, image, generator=g) for c in cams}
    batch["observation.state"] = torch.randn(b, state_dim, generator=g)
    batch["task"] = ["reach the red marker"] * b
    return batch


TEARDOWN_ABORT = "terminate called without an active exception"


def run_process(
    argv: list[str], cwd: Path | None = None, timeout: int = 900, env: dict | None = None
) -> subprocess.CompletedProcess:
    """Run a command, capturing its output, with Python's fault handler on (stacks on a crash).

    A process that aborts with TEARDOWN_ABORT at interpreter exit hit pyarrow's shutdown race (its
    threads outlive the interpreter: apache/arrow#36389, huggingface/datasets#7566; seen once in CI,
    not reproducible in 20 runs here). That one failure is run again once, visibly; a second abort,
    or any other failure, stays a failure."""
    env = {**os.environ, **(env or {}), "PYTHONFAULTHANDLER": "1"}
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    if proc.returncode == -signal.SIGABRT and TEARDOWN_ABORT in proc.stderr:
        print(f"{argv[:2]} aborted at interpreter exit (pyarrow teardown race); running it again")
        proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    return proc


def run_cli(
    name: str, args: list[str], cwd: Path | None = None, timeout: int = 900
) -> subprocess.CompletedProcess:
    """Run a console script of this venv (a real LeRobot CLI) and fail with its output."""
    exe = Path(sys.executable).with_name(name)
    proc = run_process([str(exe), *args], cwd=cwd, timeout=timeout)
    if proc.returncode != 0:
        raise AssertionError(
            f"{name} failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-8000:]}"
        )
    return proc


def tiny_train_args(
    root: Path, repo_id: str, out: Path, *extra: str, steps: int = 2, image: int = 64, batch: int = 4
) -> list[str]:
    """`lerobot-train` arguments for a few steps of a tiny Neon on a local dataset."""
    return [
        "--policy.type=neon",
        "--policy.backbone=tiny:torchvision",
        f"--policy.image_size={image}",
        "--policy.hidden_dim=64",
        "--policy.n_heads=4",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        f"--dataset.repo_id={repo_id}",
        f"--dataset.root={root}",
        "--dataset.video_backend=pyav",
        f"--steps={steps}",
        f"--batch_size={batch}",
        f"--save_freq={steps}",
        f"--output_dir={out}",
        "--num_workers=0",
        "--wandb.enable=false",
        *extra,
    ]

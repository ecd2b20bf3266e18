"""lerobot-train on 2 CPU processes (gloo: torchrun + accelerate, LeRobot's own multi-GPU path run on
CPUs), from live frames and from the feature cache. The 2-process run (batch 4 per process) must end
near the loss a 1-process run with the same global batch (8) reaches from the same seed and steps:
within 5% of what training gained over the untrained policy (measured: 0.4410 vs 0.4405 from 1.494)."""

import socket
import sys
from pathlib import Path

import pytest
import torch
from helpers import CAM, run_cli, run_process, tiny_config, tiny_train_args
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata

from lerobot_policy_neon.data.feature_cache import build_feature_cache, fill_features
from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors

pytestmark = pytest.mark.slow
REPO, STEPS = "neon/toy_g1", 30


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _train(root, out: Path, processes: int, *extra: str) -> Path:
    args = tiny_train_args(root, REPO, out, "--seed=3", *extra, steps=STEPS, batch=8 // processes)
    if processes == 1:
        run_cli("lerobot-train", args)
    else:
        exe = Path(sys.executable).parent  # this venv's console scripts
        cmd = [str(exe / "torchrun"), f"--nproc_per_node={processes}", f"--master_port={_free_port()}"]
        proc = run_process([*cmd, str(exe / "lerobot-train"), *args], env={"ACCELERATE_USE_CPU": "true"})
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
        assert f"Effective batch size: {8 // processes} x {processes} = 8" in proc.stdout + proc.stderr
    return out / "checkpoints" / f"{STEPS:06d}" / "pretrained_model"


@torch.no_grad()
def _dataset_loss(policy, pre, root) -> float:
    """The policy's training loss over every frame of the dataset, on live frames, in one batch."""
    policy.eval()
    meta = LeRobotDatasetMetadata(REPO, root=root)
    ds = LeRobotDataset(
        REPO, root=root, delta_timestamps=resolve_delta_timestamps(policy.config, meta), video_backend="pyav"
    )
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=len(ds))))
    return float(policy.forward(pre(batch))[0])


def _untrained_loss(root) -> float:
    meta = LeRobotDatasetMetadata(REPO, root=root)
    cfg = tiny_config()
    fill_features(cfg, meta)
    torch.manual_seed(3)
    pre, _ = make_neon_pre_post_processors(cfg, meta.stats)
    return _dataset_loss(NeonPolicy(cfg, dataset_meta=meta), pre, root)


def _check(root, one: Path, two: Path) -> dict:
    losses = {"untrained": _untrained_loss(root)}
    for name, ckpt in (("one_process", one), ("two_processes", two)):
        policy, pre, _ = load_policy(ckpt)
        losses[name] = _dataset_loss(policy, pre, root)
    gained = losses["untrained"] - losses["one_process"]
    assert gained > 0, losses  # training learned something
    assert abs(losses["two_processes"] - losses["one_process"]) <= 0.05 * gained, losses
    return losses


def test_two_processes_from_live_frames_match_one(toy_dataset, tmp_path):
    one = _train(toy_dataset, tmp_path / "one", 1)
    two = _train(toy_dataset, tmp_path / "two", 2)
    print(_check(toy_dataset, one, two))


def test_two_processes_from_the_feature_cache_match_one(toy_dataset, tmp_path):
    cfg = tiny_config()
    cfg.camera_keys = [CAM]
    cache = tmp_path / "cache"
    build_feature_cache(cfg, REPO, toy_dataset, cache, progress=False)
    one = _train(cache / "dataset", tmp_path / "one", 1, f"--policy.feature_cache={cache}")
    two = _train(cache / "dataset", tmp_path / "two", 2, f"--policy.feature_cache={cache}")
    print(_check(toy_dataset, one, two))

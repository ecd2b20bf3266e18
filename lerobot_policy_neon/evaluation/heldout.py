"""Train a decoder from a feature cache on most episodes and score it on the rest.

Shared by the benchmarks that compare decoder or cache variants on the same data and budget.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from ..configuration_neon import NeonConfig
from ..data.feature_cache import FeatureCache, fill_features
from ..modeling_neon import NeonPolicy
from ..processor_neon import make_neon_pre_post_processors


def train_and_score(cache: Path, steps: int, batch: int, **overrides) -> dict:
    """Train the decoder from a cache on the first 80% of episodes; score the held-out 20%."""
    ident = FeatureCache(cache).identity
    meta = LeRobotDataset(ident["dataset"]["repo_id"], root=cache / "dataset").meta
    cfg = NeonConfig(
        backbone=ident["backbone"]["id"],
        image_size=ident["image_size"],
        device="cpu",
        feature_cache=str(cache),
        token_pool=ident["backbone"].get("token_pool", 1),
        **overrides,
    )
    fill_features(cfg, meta)
    torch.manual_seed(0)
    policy = NeonPolicy(cfg, dataset_meta=meta)
    n_eps = meta.total_episodes
    split = int(0.8 * n_eps)
    delta = {"action": [i / meta.fps for i in range(cfg.chunk_size)]}
    train = LeRobotDataset(
        meta.repo_id, root=cache / "dataset", episodes=list(range(split)), delta_timestamps=delta
    )
    test = LeRobotDataset(
        meta.repo_id, root=cache / "dataset", episodes=list(range(split, n_eps)), delta_timestamps=delta
    )
    pre, _ = make_neon_pre_post_processors(cfg, meta.stats)
    opt = cfg.get_optimizer_preset().build(policy.get_optim_params())
    sched = cfg.get_scheduler_preset().build(opt, steps)
    loader = torch.utils.data.DataLoader(train, batch_size=batch, shuffle=True, drop_last=True)
    it, t0 = iter(loader), time.perf_counter()
    policy.train()
    for _ in range(steps):
        try:
            b = next(it)
        except StopIteration:
            it = iter(loader)
            b = next(it)
        loss, _ = policy(pre(b))
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.get_optim_params(), cfg.optimizer_grad_clip_norm)
        opt.step()
        sched.step()
    train_s = time.perf_counter() - t0
    policy.eval()
    losses = []
    with torch.no_grad():
        for b in torch.utils.data.DataLoader(test, batch_size=64):
            losses.append(policy(pre(b), reduction="none")[0])
        tokens, mask = policy.cache.lookup(b["index"][:1], b["task"][:1], cfg.observation_delta_indices)
        memory, cond = policy.token_proj(tokens), policy.proprio(pre(b)["observation.state"][:1])
        times = []
        for _ in range(30):
            t = time.perf_counter()
            policy.head.sample(memory, mask, cond)
            times.append(time.perf_counter() - t)
    return {
        **overrides,
        "heldout_mse": torch.cat(losses).mean().item(),
        "trainable_params": policy.trainable_parameters(),
        "train_s": round(train_s, 1),
        "steps_per_s": round(steps / train_s, 2),
        "decoder_ms_p50_b1": round(1e3 * statistics.median(times), 2),
    }

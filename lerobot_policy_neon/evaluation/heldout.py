"""Train a decoder from a feature cache on most episodes and score it on the rest.

Shared by the benchmarks that compare decoder or cache variants on the same data and budget.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from lerobot.datasets import EpisodeAwareSampler
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from tqdm import tqdm

from ..configuration_neon import NeonConfig
from ..data.feature_cache import FeatureCache, fill_features
from ..modeling_neon import NeonPolicy
from ..processor_neon import make_neon_pre_post_processors


@dataclass
class Trained:
    policy: NeonPolicy
    pre: object
    post: object
    train_s: float
    train: LeRobotDataset
    heldout: LeRobotDataset | None  # the episodes not trained on


def train_from_cache(
    cache: Path, steps: int, batch: int, holdout: float = 0.0, seed: int = 0, **overrides
) -> Trained:
    """Neon's recipe (AdamW, clipping, warmup + cosine) on the cache's dataset, in process, sampled
    as lerobot-train samples (`training_sampler`). `holdout` keeps that fraction of the episodes (the
    last ones) out of training; `seed` sets the initialisation and the batch order."""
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
    torch.manual_seed(seed)
    policy = NeonPolicy(cfg, dataset_meta=meta)
    n_eps = meta.total_episodes
    split = n_eps - int(round(holdout * n_eps)) if holdout else n_eps
    delta = {"action": [i / meta.fps for i in range(cfg.chunk_size)]}

    def subset(episodes):
        return LeRobotDataset(
            meta.repo_id,
            root=cache / "dataset",
            episodes=episodes,
            delta_timestamps=delta,
            video_backend="pyav",
        )

    train = subset(list(range(split)))
    pre, post = make_neon_pre_post_processors(cfg, meta.stats)
    opt = cfg.get_optimizer_preset().build(policy.get_optim_params())
    sched = cfg.get_scheduler_preset().build(opt, steps)
    loader = torch.utils.data.DataLoader(
        train, batch_size=batch, sampler=training_sampler(train, cfg.drop_n_last_frames, seed), drop_last=True
    )
    it, t0 = iter(loader), time.perf_counter()
    policy.train()
    for _ in tqdm(range(steps), desc=f"train {cfg.head_type}", leave=False):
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
    heldout = subset(list(range(split, n_eps))) if split < n_eps else None
    return Trained(policy, pre, post, train_s, train, heldout)


def training_sampler(dataset: LeRobotDataset, drop_n_last_frames: int, seed: int) -> EpisodeAwareSampler:
    """lerobot-train's sampler, built as it builds it: shuffled, and no frame among the last
    `drop_n_last_frames` of an episode is drawn (the policy config's, already fitted to the
    shortest episode when the policy was made)."""
    return EpisodeAwareSampler(
        dataset.meta.episodes["dataset_from_index"],
        dataset.meta.episodes["dataset_to_index"],
        episode_indices_to_use=dataset.episodes,
        drop_n_last_frames=drop_n_last_frames,
        shuffle=True,
        seed=seed,
        absolute_to_relative_idx=dataset.absolute_to_relative_idx,
    )


@torch.no_grad()
def decoder_latency_ms(trained: Trained, runs: int = 30) -> float:
    """Median time of one chunk from cached backbone features (batch 1): the decoder's own cost."""
    policy, pre = trained.policy, trained.pre
    b = pre(next(iter(torch.utils.data.DataLoader(trained.train, batch_size=1))))
    memory, mask, cond = policy.decoder_inputs(b)
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        policy.model.head.sample(memory, mask, cond)
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def train_and_score(cache: Path, steps: int, batch: int, **overrides) -> dict:
    """Train the decoder from a cache on the first 80% of episodes; score the held-out 20%."""
    trained = train_from_cache(cache, steps, batch, holdout=0.2, **overrides)
    with torch.no_grad():
        losses = [
            trained.policy(trained.pre(b), reduction="none")[0]
            for b in torch.utils.data.DataLoader(trained.heldout, batch_size=64)
        ]
    return {
        **overrides,
        "heldout_mse": torch.cat(losses).mean().item(),
        "trainable_params": trained.policy.trainable_parameters(),
        "train_s": round(trained.train_s, 1),
        "steps_per_s": round(steps / trained.train_s, 2),
        "decoder_ms_p50_b1": round(decoder_latency_ms(trained), 2),
    }

"""`train_from_cache` (the in-process trainer of synthetic_gain, head_compare, modalities and
deploy_parity) draws frames as lerobot-train does: never one among the last `drop_n_last_frames` of
an episode."""

from __future__ import annotations

import torch
from helpers import CAM, tiny_config
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_policy_neon.data.feature_cache import build_feature_cache
from lerobot_policy_neon.evaluation.heldout import train_from_cache, training_sampler

REPO, EPISODES, LENGTH = "neon/toy_g1", 6, 30  # the toy_dataset fixture's


def test_sampler_draws_every_frame_but_each_episodes_last_n_once_per_epoch(toy_dataset):
    ds = LeRobotDataset(REPO, root=toy_dataset, episodes=list(range(EPISODES)), video_backend="pyav")
    first, second = list(training_sampler(ds, 8, seed=0)), list(training_sampler(ds, 8, seed=1))
    kept = [e * LENGTH + f for e in range(EPISODES) for f in range(LENGTH - 8)]
    assert sorted(first) == sorted(second) == kept
    assert first != second  # shuffled by the seed
    assert first == list(training_sampler(ds, 8, seed=0))


def test_train_from_cache_never_trains_on_the_dropped_frames(toy_dataset, tmp_path, monkeypatch):
    cfg = tiny_config()
    cfg.camera_keys = [CAM]
    cache = build_feature_cache(cfg, REPO, toy_dataset, tmp_path / "cache", shard_size=64, progress=False)
    seen: list[int] = []
    getitem = LeRobotDataset.__getitem__

    def spy(self, idx):  # records which frame of its episode each training sample is
        item = getitem(self, idx)
        seen.append(int(item["frame_index"]))
        return item

    monkeypatch.setattr(LeRobotDataset, "__getitem__", spy)
    torch.manual_seed(0)
    trained = train_from_cache(cache, steps=12, batch=8, hidden_dim=32, n_heads=4, drop_n_last_frames=25)
    assert trained.policy.config.drop_n_last_frames == 25
    assert len(seen) == 12 * 8 and max(seen) < LENGTH - 25  # frames 0-4 only
    assert len(set(seen)) == LENGTH - 25

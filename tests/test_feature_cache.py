import hashlib
import os
import shutil

import pytest
import torch
from helpers import CAM, run_cli, tiny_config
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_policy_neon.data.feature_cache import FeatureCache, StaleCacheError, build_feature_cache
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors

REPO = "neon/toy_g1"


def digest(path):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.glob("*.safetensors"))}


def cfg_for(**kw):
    cfg = tiny_config(**kw)
    cfg.camera_keys = [CAM]
    return cfg


@pytest.fixture(scope="module")
def cache(toy_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("cache") / "c"
    build_feature_cache(cfg_for(), REPO, toy_dataset, out, shard_size=64, progress=False)
    return out


def test_rebuild_is_byte_identical(cache, toy_dataset, tmp_path):
    again = build_feature_cache(cfg_for(), REPO, toy_dataset, tmp_path / "c2", shard_size=64, progress=False)
    assert digest(cache) == digest(again) and len(digest(cache)) >= 3


def test_interrupted_build_resumes_without_recomputing(cache, toy_dataset, tmp_path):
    part = tmp_path / "part"
    shutil.copytree(cache, part)
    (part / "cache.json").unlink()
    (part / "shard-00001.safetensors").unlink()
    (part / ".shard-00001.tmp").write_bytes(b"torn write")  # a crash mid-write leaves only a temp file
    with pytest.raises(FileNotFoundError, match="resumes"):
        FeatureCache(part)
    kept = (part / "shard-00000.safetensors").stat().st_mtime_ns
    build_feature_cache(cfg_for(), REPO, toy_dataset, part, shard_size=64, progress=False)
    assert (part / "shard-00000.safetensors").stat().st_mtime_ns == kept  # not computed twice
    assert digest(part) == digest(cache)


def test_mismatched_caches_are_refused(cache, toy_dataset, toy_dataset_test, tmp_path):
    with pytest.raises(StaleCacheError, match="image_size"):
        FeatureCache(cache).check(cfg_for(image_size=32))
    with pytest.raises(StaleCacheError, match="another version of the dataset"):
        FeatureCache(cache).check_dataset(toy_dataset_test)
    with pytest.raises(StaleCacheError, match="fingerprint"):  # building into a cache of another dataset
        build_feature_cache(
            cfg_for(), "neon/toy_g1_test", toy_dataset_test, cache, shard_size=64, progress=False
        )


def test_per_window_cache_refuses_another_layer_or_window(tmp_path, toy_dataset):
    cfg = cfg_for(backbone="tiny:qwen2_5_vl", select_layer=2, image_size=56)
    out = build_feature_cache(cfg, REPO, toy_dataset, tmp_path / "q", shard_size=256, progress=False)
    FeatureCache(out).check(cfg)
    with pytest.raises(StaleCacheError, match="select_layer"):
        FeatureCache(out).check(cfg_for(backbone="tiny:qwen2_5_vl", select_layer=3, image_size=56))
    with pytest.raises(StaleCacheError, match="n_obs_frames"):  # its tokens are the whole clip's
        FeatureCache(out).check(
            cfg_for(backbone="tiny:qwen2_5_vl", select_layer=2, image_size=56, n_obs_frames=2)
        )


def _first_batch(root, cfg, n=6):
    fps = 10
    delta = {CAM: [i / fps for i in cfg.observation_delta_indices], "action": [i / fps for i in range(16)]}
    ds = LeRobotDataset(REPO, root=root, delta_timestamps=delta, video_backend="pyav")
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=n, shuffle=False)))
    return batch, ds.meta.stats


@pytest.mark.parametrize("window", [{}, {"n_obs_frames": 2, "frame_stride": 2}])
def test_cached_and_live_training_give_the_same_loss_and_predictions(cache, toy_dataset, window):
    """Also for a window the cache was not built with: a per-frame cache holds frames, not windows."""
    live_cfg = cfg_for(**window)
    torch.manual_seed(0)
    live = NeonPolicy(live_cfg)
    cached_cfg = cfg_for(feature_cache=str(cache), **window)
    cached = NeonPolicy(cached_cfg)
    cached.load_state_dict(live.state_dict())
    batch, stats = _first_batch(toy_dataset, live_cfg)
    pre, _ = make_neon_pre_post_processors(live_cfg, stats)
    b = pre(dict(batch))
    no_video = {k: v for k, v in b.items() if k != CAM}
    loss_live, _ = live(b)
    loss_cached, _ = cached(no_video)
    torch.testing.assert_close(loss_cached, loss_live, rtol=5e-3, atol=1e-4)
    # the same checkpoint on live frames (its backbone built) predicts what the cache predicts
    tok_live, _ = live.model.backbone(live._inputs(b, live=False)[0], b["task"])
    tok_cache, _ = cached.cache.lookup(b["index"], b["task"], live_cfg.observation_delta_indices)
    torch.testing.assert_close(tok_cache, tok_live, rtol=2e-3, atol=2e-3)


def test_cached_training_runs_under_cpu_autocast(cache, toy_dataset):
    """`--policy.use_amp=true` on a CPU: lerobot-train's accelerate autocasts to bfloat16 around
    forward; the float16 rows of the cache are read outside it and the loss stays the fp32 one."""
    cfg = cfg_for(feature_cache=str(cache))
    torch.manual_seed(0)
    policy = NeonPolicy(cfg)
    batch, stats = _first_batch(toy_dataset, cfg)
    pre, _ = make_neon_pre_post_processors(cfg, stats)
    b = {k: v for k, v in pre(dict(batch)).items() if k != CAM}
    fp32, _ = policy(b)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        amp, _ = policy(b)
        policy.cache.lookup(b["index"], b["task"], cfg.observation_delta_indices)  # a nested read
        assert torch.is_autocast_enabled("cpu")  # reads leave the caller's autocast as it was
    amp.backward()
    torch.testing.assert_close(amp.float(), fp32, rtol=5e-2, atol=1e-3)
    assert all(
        p.grad.dtype == torch.float32 and p.grad.isfinite().all()
        for p in policy.parameters()
        if p.grad is not None
    )


@pytest.mark.slow
def test_two_process_build_equals_one_process(cache, toy_dataset, tmp_path):
    out = tmp_path / "ddp"
    env = {**os.environ, "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": "29517"}
    os.environ.update(env)
    run_cli(
        "accelerate",
        [
            "launch",
            "--cpu",
            "--num_processes",
            "2",
            "--num_machines",
            "1",
            "--mixed_precision",
            "no",
            "--dynamo_backend",
            "no",
            "--main_process_port",
            "29517",
            "-m",
            "lerobot_policy_neon.cli",
            "cache-features",
            "--policy.type=neon",
            "--policy.backbone=tiny:torchvision",
            "--policy.image_size=64",
            "--policy.hidden_dim=64",
            "--policy.n_heads=4",
            "--policy.device=cpu",
            f"--dataset.repo_id={REPO}",
            f"--dataset.root={toy_dataset}",
            f"--output={out}",
            "--shard_size=64",
        ],
    )
    assert digest(out) == digest(cache)


def test_augmented_views_are_cached_deterministically(cache, toy_dataset, tmp_path):
    out = build_feature_cache(
        cfg_for(), REPO, toy_dataset, tmp_path / "aug", shard_size=64, augment_views=2, progress=False
    )
    c, plain = FeatureCache(out), FeatureCache(cache)
    assert c.layout.views == 3 and c.identity["augment_views"] == 2
    idx, tasks, deltas = torch.tensor([3, 40, 100]), ["follow the square"] * 3, [-3, -2, -1, 0]
    base, _ = plain.lookup(idx, tasks, deltas)
    v0, _ = c.lookup(idx, tasks, deltas, torch.zeros(3, dtype=torch.long))
    v2, _ = c.lookup(idx, tasks, deltas, torch.full((3,), 2))
    torch.testing.assert_close(v0, base)  # view 0 is the frame itself
    assert (v2 - v0).abs().max() > 1e-3  # an augmented view is not
    again = build_feature_cache(
        cfg_for(), REPO, toy_dataset, tmp_path / "aug2", shard_size=64, augment_views=2, progress=False
    )
    assert digest(out) == digest(again)
    with pytest.raises(StaleCacheError, match="augment_views"):
        build_feature_cache(cfg_for(), REPO, toy_dataset, out, shard_size=64, augment_views=1, progress=False)
    policy = NeonPolicy(cfg_for(feature_cache=str(out))).train()
    assert policy.cache.random_views(200).unique().numel() == 3


def test_pooled_tokens_match_live_and_are_part_of_the_identity(cache, toy_dataset, tmp_path):
    cfg = cfg_for(token_pool=2)
    out = build_feature_cache(cfg, REPO, toy_dataset, tmp_path / "pool", shard_size=64, progress=False)
    pooled = FeatureCache(out)
    with pytest.raises(StaleCacheError, match="token_pool"):
        pooled.check(cfg_for())
    batch, stats = _first_batch(toy_dataset, cfg, n=3)
    pre, _ = make_neon_pre_post_processors(cfg, stats)
    b = pre(dict(batch))
    live = NeonPolicy(cfg)
    tok_live, _ = live.model.backbone(live._inputs(b, live=False)[0], b["task"])
    tok_cache, _ = pooled.lookup(b["index"], b["task"], cfg.observation_delta_indices)
    img_pool, _, txt_pool, _ = pooled.lookup_split(b["index"], b["task"], cfg.observation_delta_indices)
    img_full, _, txt_full, _ = FeatureCache(cache).lookup_split(
        b["index"], b["task"], cfg.observation_delta_indices
    )
    assert img_pool.shape[1] == img_full.shape[1] // 4  # 2x2 pooling: a quarter of the image tokens
    torch.testing.assert_close(txt_pool, txt_full)  # the words are not pooled
    torch.testing.assert_close(tok_cache, tok_live, rtol=2e-3, atol=2e-3)


def test_frames_read_by_episode_equal_the_dataset_items(toy_dataset):
    """The cache decodes each episode's frames in one call; they must be `dataset[i]`'s, exactly,
    across episode boundaries (episodes are 30 frames; 25..95 spans four)."""
    from lerobot_policy_neon.data.episode_frames import decodes_by_episode, frames_in_order

    ds = LeRobotDataset(REPO, root=toy_dataset, video_backend="pyav")
    assert decodes_by_episode(ds, [CAM])
    got = list(frames_in_order(ds, [CAM], 25, 95))
    assert [i for i, _, _ in got] == list(range(25, 95))
    for i, episode, frames in got:
        item = ds[i]
        assert episode == int(item["episode_index"]) and torch.equal(frames[CAM], item[CAM]), (
            f"frame {i} differs"
        )

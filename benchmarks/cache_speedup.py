"""Training speed of the stride-32 MobileNetV2 model (the CPU preset before 2026-12-18) from live
frames vs from the feature cache (same machine, one run).

    python benchmarks/cache_speedup.py [--steps 20] [--batch-size 16] [--episodes 20]

Records an expert reach dataset in the sim, builds the cache (timed), then runs the same training
step (dataloader + preprocessor + forward + backward + AdamW) from live video frames and from the
cache. It also counts the floating-point operations of one step in each mode (torch's
FlopCounterMode): their ratio is what removing the backbone can save in compute. Needs
MobileNetV2/MiniLM weights in TORCH_HOME / HF_HUB_CACHE. Last line: JSON figures.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from torch.utils.flop_counter import FlopCounterMode

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.data.feature_cache import build_feature_cache, fill_features
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors
from lerobot_policy_neon.sim.record import record_expert

REPO = "neon/sim_reach"


def policy_config(image_size: int, cache: str | None = None) -> NeonConfig:
    return NeonConfig(
        backbone="torchvision:mobilenet_v2", image_size=image_size, device="cpu", feature_cache=cache
    )


def time_training(root: Path, cfg: NeonConfig, steps: int, batch_size: int, workers: int) -> dict:
    meta = LeRobotDataset(REPO, root=root, video_backend="pyav").meta
    fill_features(cfg, meta)
    policy = NeonPolicy(cfg, dataset_meta=meta)
    fps = meta.fps
    delta = {k: [i / fps for i in cfg.observation_delta_indices] for k in meta.camera_keys}
    delta["action"] = [i / fps for i in cfg.action_delta_indices]
    ds = LeRobotDataset(REPO, root=root, delta_timestamps=delta, video_backend="pyav")
    pre, _ = make_neon_pre_post_processors(cfg, meta.stats)
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-4)
    loader = torch.utils.data.DataLoader(
        ds,
        batch_size=batch_size,
        shuffle=True,
        num_workers=workers,
        drop_last=True,
        persistent_workers=workers > 0,
    )
    policy.train()
    times, it = [], iter(loader)
    with FlopCounterMode(display=False) as flops:  # one step's forward + backward, counted not timed
        loss, _ = policy(pre(next(it)))
        loss.backward()
    opt.zero_grad()
    for step in range(steps + 2):  # 2 warm-up steps
        t0 = time.perf_counter()
        try:
            batch = next(it)
        except StopIteration:
            it = iter(loader)
            batch = next(it)
        loss, _ = policy(pre(batch))
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step >= 2:
            times.append(time.perf_counter() - t0)
    s = statistics.median(times)
    return {
        "step_s_p50": s,
        "steps_per_s": 1.0 / s,
        "samples_per_s": batch_size / s,
        "gflop_per_step": flops.get_total_flops() / 1e9,
    }


QWEN25_VL_7B_HIDDEN = 3584  # hidden_size in Qwen/Qwen2.5-VL-7B-Instruct's config.json


def qwen_video_tokens_per_window(image_size: int, n_frames: int = 4) -> int:
    """Video tokens a Qwen2.5-VL window yields for one camera: the tiny twin's processor has the
    real one's geometry (14 px patches, 2x2 merge, 2-frame temporal patches), so the count is the
    3B/7B count. The instruction adds its own tokens (about ten for a short command)."""
    from lerobot_policy_neon.model.backbones.qwen2_5_vl import QwenVideoBackbone

    proc = QwenVideoBackbone.tiny_processor()
    px = image_size * image_size
    out = proc(
        text=["<|vision_start|><|video_pad|><|vision_end|>"],
        videos=[torch.rand(n_frames, 3, image_size, image_size)],
        videos_kwargs={"do_rescale": False, "size": {"shortest_edge": px, "longest_edge": px}},
        return_tensors="pt",
    )
    return int((out["input_ids"] == proc.video_token_id).sum())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "reach"
        record_expert(root, "reach", args.episodes, image_size=args.image_size, seed=0, progress=False)
        frames = LeRobotDataset(REPO, root=root, video_backend="pyav").num_frames
        t0 = time.perf_counter()
        cache = build_feature_cache(
            policy_config(args.image_size), REPO, root, Path(tmp) / "cache", progress=False
        )
        build_s = time.perf_counter() - t0
        size = sum(p.stat().st_size for p in cache.glob("*.safetensors"))
        live = time_training(root, policy_config(args.image_size), args.steps, args.batch_size, args.workers)
        cached = time_training(
            cache / "dataset",
            policy_config(args.image_size, str(cache)),
            args.steps,
            args.batch_size,
            args.workers,
        )
    ratio = cached["steps_per_s"] / live["steps_per_s"]
    q_tokens = qwen_video_tokens_per_window(224)
    q_bytes = q_tokens * QWEN25_VL_7B_HIDDEN * 2  # fp16
    print(f"dataset: {frames} frames, {args.image_size}px, batch {args.batch_size}, window 4 frames")
    print(f"{'mode':8} {'steps/s':>8} {'samples/s':>10}")
    for name, r in (("live", live), ("cached", cached)):
        print(f"{name:8} {r['steps_per_s']:8.2f} {r['samples_per_s']:10.1f}")
    print(
        f"compute per step: live {live['gflop_per_step']:.1f} GFLOP, cached {cached['gflop_per_step']:.1f} GFLOP "
        f"(the decoder's forward + backward): removing the backbone saves at most "
        f"{live['gflop_per_step'] / cached['gflop_per_step']:.1f}x in compute"
    )
    print(
        f"speed-up {ratio:.1f}x; cache build {build_s:.1f} s, {size / 1e6:.1f} MB ({size / frames / 1e3:.1f} kB/frame)"
    )
    print(
        f"Qwen2.5-VL-7B-sized cache (computed, not run): {q_tokens} video tokens per 224 px 4-frame window x "
        f"{QWEN25_VL_7B_HIDDEN} x 2 bytes = {q_bytes / 1e6:.2f} MB per frame and camera, plus "
        f"{QWEN25_VL_7B_HIDDEN * 2 / 1e3:.1f} kB per instruction token"
    )
    print(
        json.dumps(
            {
                "qwen2_5_vl_7b_video_bytes_per_frame_computed": q_bytes,
                "live_steps_per_s": round(live["steps_per_s"], 3),
                "cached_steps_per_s": round(cached["steps_per_s"], 3),
                "live_samples_per_s": round(live["samples_per_s"], 1),
                "cached_samples_per_s": round(cached["samples_per_s"], 1),
                "speedup_x": round(ratio, 1),
                "live_gflop_per_step": round(live["gflop_per_step"], 2),
                "cached_gflop_per_step": round(cached["gflop_per_step"], 2),
                "cache_build_s": round(build_s, 1),
                "cache_MB": round(size / 1e6, 2),
                "cache_bytes_per_frame": round(size / frames),
                "frames": frames,
                "image_size": args.image_size,
                "batch_size": args.batch_size,
            }
        )
    )


if __name__ == "__main__":
    main()

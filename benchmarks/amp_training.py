"""A training step of the CPU preset from the feature cache in float32 and under bfloat16 autocast
(`lerobot-train --policy.use_amp=true`: accelerate autocasts forward to bfloat16 on a CPU).

    python benchmarks/amp_training.py [--steps 20] [--scenes 10] [--suite g1_object]

Records a small multi-task suite dataset in the sim, builds the preset's feature cache, then runs
the same batches through two copies of one initialised policy (each with its own AdamW), the
float32 step and the autocast step interleaved so that the machine's drift falls on both: forward
(with the instruction contrast's second pass), backward, optimizer step. Prints the median per
mode, their ratio, and the loss of both copies over the same steps (a short-range check that they
learn alike; success over a whole run is `benchmarks/language.py --preset` with `use_amp`); then a
streamed chunk at batch 1 with and without autocast (lerobot-eval autocasts a `use_amp` policy).
Needs MobileNetV2/MiniLM weights in TORCH_HOME / HF_HUB_CACHE. Last line: JSON figures.
"""

from __future__ import annotations

import argparse
import copy
import json
import statistics
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.cpu_precision import cpu_bfloat16_is_native
from lerobot_policy_neon.data.feature_cache import build_feature_cache, fill_features
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors
from lerobot_policy_neon.sim.record import record_suite

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "configs" / "cpu_demo.json"
REPO = "neon/amp_training"


def batches(root: Path, cfg: NeonConfig, batch_size: int, fps: int):
    delta = {"action": [i / fps for i in cfg.action_delta_indices]}
    ds = LeRobotDataset(REPO, root=root, delta_timestamps=delta, video_backend="pyav")
    loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=True, drop_last=True)
    while True:
        yield from loader


def step(policy: NeonPolicy, opt, batch: dict, amp: bool) -> tuple[float, float]:
    t0 = time.perf_counter()
    with torch.autocast("cpu", dtype=torch.bfloat16) if amp else nullcontext():
        loss, _ = policy(batch)
    opt.zero_grad()
    loss.backward()
    opt.step()
    return time.perf_counter() - t0, loss.item()


def streamed_chunk_ms(policy: NeonPolicy, cam: str, image_size: int, runs: int) -> dict:
    """A live call per new frame (lerobot-eval's calls, the window's older frames kept), on two copies
    of the trained weights, one under autocast as lerobot-eval runs a `use_amp` policy; interleaved."""
    cache, policy.cache = policy.cache, None  # open shard files do not copy; live calls never read them
    copies = {k: copy.deepcopy(policy).eval() for k in ("fp32", "bf16")}
    policy.cache = cache
    frames = [torch.rand(1, 3, image_size, image_size) for _ in range(runs + 4)]
    live = {"observation.state": torch.zeros(1, policy.state_dim), "task": ["touch the red block"]}
    times = {k: [] for k in copies}
    with torch.no_grad():
        for i, frame in enumerate(frames):
            for name, p in copies.items():
                with torch.autocast("cpu", dtype=torch.bfloat16) if name == "bf16" else nullcontext():
                    t0 = time.perf_counter()
                    p.predict_action_chunk({**live, cam: frame})
                    if i >= 4:  # the window is full and warm
                        times[name].append(time.perf_counter() - t0)
    return {k: 1000 * statistics.median(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20, help="timed steps per mode (after 2 warm-up steps)")
    ap.add_argument("--scenes", type=int, default=10, help="recorded scenes per task")
    ap.add_argument("--suite", default="g1_object")
    ap.add_argument("--batch-size", type=int, default=16)
    args = ap.parse_args()
    torch.set_num_threads(2)
    preset = json.loads(PRESET.read_text())["policy"]
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        record_suite(
            args.suite,
            args.scenes,
            data,
            image_size=preset["image_size"],
            seed=1000,
            repo_id=REPO,
            every_instruction=True,
            progress=False,
        )
        base = {k: v for k, v in preset.items() if k != "type"}
        cache = build_feature_cache(NeonConfig(**base), REPO, data, Path(tmp) / "cache", progress=False)
        cfg = NeonConfig(**base, feature_cache=str(cache))
        meta = LeRobotDataset(REPO, root=cache / "dataset", video_backend="pyav").meta
        fill_features(cfg, meta)
        torch.manual_seed(0)
        policies = {"fp32": NeonPolicy(cfg, dataset_meta=meta).train()}
        policies["bf16"] = copy.deepcopy(policies["fp32"])
        opts = {k: torch.optim.AdamW(p.get_optim_params(), lr=1e-4) for k, p in policies.items()}
        pre, _ = make_neon_pre_post_processors(cfg, meta.stats)
        it = batches(cache / "dataset", cfg, args.batch_size, meta.fps)
        times = {k: [] for k in policies}
        losses = {k: [] for k in policies}
        for i in range(args.steps + 2):
            batch = pre(next(it))
            order = list(policies) if i % 2 == 0 else list(policies)[::-1]
            for name in order:
                torch.manual_seed(i)  # the same wrong instructions and phrasings for both copies
                s, loss = step(policies[name], opts[name], dict(batch), amp=name == "bf16")
                losses[name].append(loss)
                if i >= 2:
                    times[name].append(s)
        frames = meta.total_frames
        chunk = streamed_chunk_ms(policies["bf16"], cfg.cameras[0], cfg.image_size, args.steps)
    ms = {k: 1000 * statistics.median(v) for k, v in times.items()}
    native = cpu_bfloat16_is_native()
    print(
        f"{args.suite}, {args.scenes} scenes per task ({frames} frames), CPU preset "
        f"({preset['backbone']}, {preset['image_size']} px, language_contrast {preset['language_contrast']}), "
        f"batch {args.batch_size}, {args.steps} steps per mode, interleaved; CPU bfloat16 in hardware "
        f"(AVX-512 BF16 or AMX): {native}"
    )
    print("| mode | step ms p50 | loss, first step | loss, last step |")
    print("|---|---|---|---|")
    for k in policies:
        print(f"| {k} | {ms[k]:.0f} | {losses[k][0]:.3f} | {losses[k][-1]:.3f} |")
    speedup = ms["fp32"] / ms["bf16"]
    print(f"bfloat16 autocast: {speedup:.2f}x the float32 step")
    print(
        f"streamed chunk at batch 1 (a live call per new frame): {chunk['fp32']:.1f} ms in float32, "
        f"{chunk['bf16']:.1f} ms under autocast (how lerobot-eval runs a use_amp policy)"
    )
    print(
        json.dumps(
            {
                "train_step_ms_p50_fp32": round(ms["fp32"], 1),
                "train_step_ms_p50_bf16_autocast": round(ms["bf16"], 1),
                "amp_speedup_x": round(speedup, 2),
                "loss_last_fp32": round(losses["fp32"][-1], 4),
                "loss_last_bf16_autocast": round(losses["bf16"][-1], 4),
                "streamed_chunk_ms_p50_fp32": round(chunk["fp32"], 1),
                "streamed_chunk_ms_p50_bf16_autocast": round(chunk["bf16"], 1),
                "batch_size": args.batch_size,
                "frames": frames,
                "cpu_bfloat16_native": native,
            }
        )
    )


if __name__ == "__main__":
    main()

"""Trainable parameters, checkpoint size, decoder-only and full predict_action_chunk latency,
with and without streaming encoding.

    python benchmarks/policy_latency.py [--runs 20] [--image-size 224] [--compile]

Presets: the CPU preset (configs/cpu_demo.json's backbone: frozen MobileNetV2 cut at stride 16 +
MiniLM, needs their weights in TORCH_HOME / HF_HUB_CACHE), the tiny Qwen2.5-VL twin, and the
stride-32 MobileNetV2 the preset used before (4x fewer image tokens). Medians over runs, batch 1
and 8, one camera x 4 frames.
"full window": the old path, every call encodes the whole 4-frame window (a window batch, the frame
memo emptied before each call); "streamed": a live call with one new frame, the window's other three
reuse their features; "window resent": a whole window per call whose three older frames came in the
previous call (what `neon serve` sessions and NeonClient send), found again by content
(model/frame_memo.py). Streaming is for the CNN family; the video language models re-encode the clip
(see model/network.py). The golf decoder's
FLOPs are counted by torch's FlopCounterMode; with --compile the same decoder is also timed with
`--policy.compile_head=true` (torch.compile, static shapes; compile time printed apart). The last line is one JSON object with the headline figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import tempfile
import time
from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from torch.utils.flop_counter import FlopCounterMode

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.modeling_neon import NeonPolicy

CAM = "observation.images.ego_view"
PRESET = Path(__file__).resolve().parents[1] / "configs" / "cpu_demo.json"
STRIDE32 = "torchvision:mobilenet_v2"


def median_ms(fn, runs: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def bench(name: str, backbone: str, image_size: int, runs: int, compile_head: bool = False) -> dict:
    inp = {
        CAM: PolicyFeature(FeatureType.VISUAL, (3, image_size, image_size)),
        "observation.state": PolicyFeature(FeatureType.STATE, (17,)),
    }
    cfg = NeonConfig(
        backbone=backbone,
        device="cpu",
        image_size=image_size,
        input_features=inp,
        output_features={"action": PolicyFeature(FeatureType.ACTION, (17,))},
    )
    policy = NeonPolicy(cfg).eval()
    with tempfile.TemporaryDirectory() as d:
        policy.save_pretrained(d)
        ckpt_mb = (Path(d) / "model.safetensors").stat().st_size / 1e6
    row = {
        "preset": name,
        "backbone": backbone,
        "image_size": image_size,
        "trainable_params": policy.trainable_parameters(),
        "total_params": sum(p.numel() for p in policy.parameters()),
        "checkpoint_MB": round(ckpt_mb, 2),
    }
    for b in (1, 8):
        batch = {
            CAM: torch.rand(b, 4, 3, image_size, image_size),
            "observation.state": torch.randn(b, 17),
            "task": ["pick up the red block"] * b,
        }
        with torch.no_grad():
            memory, mask, cond = policy.decoder_inputs(batch)
            row[f"decoder_ms_b{b}"] = round(
                median_ms(lambda m=memory, k=mask, c=cond: policy.model.head.sample(m, k, c), runs), 3
            )
            row[f"predict_chunk_ms_b{b}"] = round(
                median_ms(lambda bt=batch: _full_window(policy, bt), max(3, runs // 4)), 2
            )
            if b == 1:
                with FlopCounterMode(display=False) as flops:
                    policy.model.head.sample(memory, mask, cond)
                row["decoder_gflop"] = round(flops.get_total_flops() / 1e9, 3)
                if compile_head:
                    row.update(_compiled_decoder(cfg, policy, memory, mask, cond, runs))
                row["streamed_chunk_ms_b1"] = _streamed_ms(policy, batch, image_size, runs)
                row["resent_window_chunk_ms_b1"] = _resent_window_ms(policy, batch, image_size, runs)
    return row


def _compiled_decoder(cfg: NeonConfig, policy, memory, mask, cond, runs: int) -> dict:
    """The same decoder weights with compile_head=True: its first call (compiling) and its median."""
    compiled = NeonPolicy(dataclasses.replace(cfg, compile_head=True)).eval()
    compiled.model.head.load_state_dict(policy.model.head.state_dict())
    t0 = time.perf_counter()
    compiled.model.head.sample(memory, mask, cond)
    first_s = time.perf_counter() - t0
    diff = (
        compiled.model.head.sample(memory, mask, cond) - policy.model.head.sample(memory, mask, cond)
    ).abs()
    ms = median_ms(lambda: compiled.model.head.sample(memory, mask, cond), runs)
    return {
        "decoder_compiled_ms_b1": round(ms, 3),
        "compile_s": round(first_s, 1),
        "compiled_max_abs_diff": float(diff.max()),
    }


def _full_window(policy, batch: dict):
    policy.model.frame_memo.clear()  # nothing kept: every frame of the window is encoded
    return policy.predict_action_chunk(batch)


def _resent_window_ms(policy, batch: dict, image_size: int, runs: int) -> float | None:
    """A whole sliding window per call (3 of its 4 frames sent before); None if the family does not stream."""
    if not policy.model.streams_frames:
        return None
    frames = [torch.rand(1, 3, image_size, image_size) for _ in range(runs + 8)]
    calls = iter(torch.stack(frames[t - 3 : t + 1], dim=1) for t in range(3, len(frames)))
    live = {"observation.state": batch["observation.state"], "task": batch["task"]}
    policy.model.frame_memo.clear()
    with torch.no_grad():
        return round(median_ms(lambda: policy.predict_action_chunk({**live, CAM: next(calls)}), runs), 2)


def _streamed_ms(policy, batch: dict, image_size: int, runs: int) -> float | None:
    """A live call per new frame once the window is full; None where the family does not stream."""
    if not policy.model.streams_frames:
        return None
    frames = iter([torch.rand(1, 3, image_size, image_size) for _ in range(runs + 8)])
    live = {"observation.state": batch["observation.state"], "task": batch["task"]}
    policy.reset()
    with torch.no_grad():
        for _ in range(3):  # fill the window
            policy.predict_action_chunk({**live, CAM: next(frames)})
        return round(median_ms(lambda: policy.predict_action_chunk({**live, CAM: next(frames)}), runs), 2)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--image-size", type=int, default=224)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--compile", action="store_true", help="also time the torch.compile'd golf decoder")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    preset = json.loads(PRESET.read_text())["policy"]["backbone"]
    rows = [
        bench(f"cpu preset ({preset} + MiniLM)", preset, args.image_size, args.runs, args.compile),
        bench("tiny Qwen2.5-VL twin", "tiny:qwen2_5_vl", args.image_size, args.runs),
        bench("stride-32 MobileNetV2 + MiniLM (the preset before)", STRIDE32, args.image_size, args.runs),
    ]
    cols = [
        "preset",
        "trainable_params",
        "checkpoint_MB",
        "decoder_gflop",
        "decoder_ms_b1",
        "decoder_ms_b8",
        "predict_chunk_ms_b1",
        "streamed_chunk_ms_b1",
        "resent_window_chunk_ms_b1",
        "predict_chunk_ms_b8",
    ]
    print(" | ".join(cols))
    for r in rows:
        print(" | ".join(str(r[c]) for c in cols))
    cpu, tiny, stride32 = rows
    if args.compile:
        print(
            f"golf decoder b1, torch.compile: {cpu['decoder_compiled_ms_b1']} ms (eager {cpu['decoder_ms_b1']} ms; "
            f"first call {cpu['compile_s']} s; max |diff| {cpu['compiled_max_abs_diff']:.1e})"
        )
    print(
        json.dumps(
            {
                "cpu_trainable_params": cpu["trainable_params"],
                "cpu_checkpoint_MB": cpu["checkpoint_MB"],
                "cpu_decoder_ms_p50_b1": cpu["decoder_ms_b1"],
                "cpu_decoder_ms_p50_b8": cpu["decoder_ms_b8"],
                "cpu_predict_chunk_ms_p50_b1": cpu["predict_chunk_ms_b1"],
                "cpu_predict_chunk_ms_p50_b8": cpu["predict_chunk_ms_b8"],
                "chunk_ms_p50": cpu["streamed_chunk_ms_b1"],
                "chunk_ms_p50_full_window": cpu["predict_chunk_ms_b1"],
                "streaming_speedup": round(cpu["predict_chunk_ms_b1"] / cpu["streamed_chunk_ms_b1"], 2),
                "resent_window_chunk_ms_p50": cpu["resent_window_chunk_ms_b1"],
                "golf_decoder_ms_p50": cpu["decoder_ms_b1"],
                "golf_decoder_gflop": cpu["decoder_gflop"],
                **({"golf_decoder_compiled_ms_p50": cpu["decoder_compiled_ms_b1"]} if args.compile else {}),
                "stride32_decoder_ms_p50_b1": stride32["decoder_ms_b1"],
                "stride32_chunk_ms_p50": stride32["streamed_chunk_ms_b1"],
                "tiny_qwen_predict_chunk_ms_p50_b1": tiny["predict_chunk_ms_b1"],
                "tiny_qwen_predict_chunk_ms_p50_b8": tiny["predict_chunk_ms_b8"],
                "image_size": args.image_size,
                "threads": args.threads,
            }
        )
    )


if __name__ == "__main__":
    main()

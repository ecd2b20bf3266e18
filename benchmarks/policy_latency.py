"""Trainable parameters, checkpoint size, decoder-only and full predict_action_chunk latency,
with and without streaming encoding.

    python benchmarks/policy_latency.py [--runs 20] [--image-size 224] [--compile]

Presets: the CPU preset (configs/cpu_demo.json's backbone: frozen MobileNetV2 cut at stride 16 +
MiniLM, needs their weights in TORCH_HOME / HF_HUB_CACHE), the tiny Qwen2.5-VL twin, the stride-32
MobileNetV2 the preset used before (4x fewer image tokens), and the CPU preset with a narrow head
(configs/cpu_narrow.json: hidden_dim 256 instead of 512, a quarter of the decoder's FLOPs and weight bytes). Medians over
runs, batch 1 and 8, one camera x 4 frames.
"full window": the old path, every call encodes the whole 4-frame window (a window batch, the frame
memo emptied before each call); "streamed": a live call with one new frame, the window's other three
reuse their features; "window resent": a whole window per call whose three older frames came in the
previous call (what `neon serve` sessions and NeonClient send), found again by content
(model/frame_memo.py). Streaming is for the CNN family; the video language models re-encode the clip
(see model/network.py). "keys ahead": in a streamed call the golf head's keys and values of the
image tokens are computed frame by frame and kept (model/streamed_keys.py); the "old path" columns
project the whole memory in the head, measured in the same run on a copy of the same weights, calls
interleaved. "decoder, streamed" is the decoder's share of a streamed call (position columns, norm,
FiLM, keys/values, the head) from the window's kept per-frame projections. The golf decoder's
FLOPs are counted by torch's FlopCounterMode; so are the flow head's (2 DiT layers x 4 Euler steps, on
the CPU preset's memory), timed with its context's keys and values kept across the steps and, on a
copy, projected at every step. With --compile the same decoder is also timed with
`--policy.compile_head=true` (torch.compile, static shapes; compile time printed apart). The last line is one JSON object with the headline figures.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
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
NARROW_PRESET = PRESET.with_name("cpu_narrow.json")  # the preset with a narrow head


def median_ms(fn, runs: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def _config(backbone: str, image_size: int, **kw) -> NeonConfig:
    inp = {
        CAM: PolicyFeature(FeatureType.VISUAL, (3, image_size, image_size)),
        "observation.state": PolicyFeature(FeatureType.STATE, (17,)),
    }
    out = {"action": PolicyFeature(FeatureType.ACTION, (17,))}
    return NeonConfig(
        backbone=backbone, device="cpu", image_size=image_size, input_features=inp, output_features=out, **kw
    )


def _batch(b: int, image_size: int) -> dict:
    return {
        CAM: torch.rand(b, 4, 3, image_size, image_size),
        "observation.state": torch.randn(b, 17),
        "task": ["pick up the red block"] * b,
    }


def flow_decoder(backbone: str, image_size: int, runs: int) -> dict:
    """The flow head (2 DiT layers x 4 Euler steps) at batch 1 on a window's memory: its FLOPs, and
    its time with the context's keys and values kept across the steps and (old path, a copy of the
    same weights) projected at every step, interleaved."""
    policy = NeonPolicy(_config(backbone, image_size, head_type="flow")).eval()
    old = copy.deepcopy(policy.model.head)
    old.keeping_context = lambda context: contextlib.nullcontext()
    with torch.no_grad():
        memory, mask, cond = policy.decoder_inputs(_batch(1, image_size))
        noise = torch.randn(1, policy.config.chunk_size, policy.config.action_dim)
        with FlopCounterMode(display=False) as flops:
            policy.model.head.sample(memory, mask, cond, noise=noise)
        with FlopCounterMode(display=False) as old_flops:
            old.sample(memory, mask, cond, noise=noise)
        kept, every_step = _interleaved_ms(
            [lambda h=h: h.sample(memory, mask, cond, noise=noise) for h in (policy.model.head, old)], runs
        )
    return {
        "flow_decoder_gflop": round(flops.get_total_flops() / 1e9, 3),
        "flow_decoder_gflop_old_path": round(old_flops.get_total_flops() / 1e9, 3),
        "flow_decoder_ms_b1": kept,
        "flow_decoder_ms_b1_old_path": every_step,
    }


def bench(name: str, backbone: str, image_size: int, runs: int, compile_head: bool = False, **kw) -> dict:
    cfg = _config(backbone, image_size, **kw)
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
        batch = _batch(b, image_size)
        with torch.no_grad():
            policy.model.keys_ahead, keys_ahead = False, policy.model.keys_ahead  # the whole memory
            memory, mask, cond = policy.decoder_inputs(batch)
            policy.model.keys_ahead = keys_ahead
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
                if policy.model.streams_frames:
                    row.update(_streaming(policy, batch, image_size, runs))
    return row


def _streaming(policy, batch: dict, image_size: int, runs: int) -> dict:
    """Streamed and resent-window chunks, and the decoder's share of a streamed call, with keys ahead
    and on the old path (a copy of the weights), interleaved call by call."""
    old = copy.deepcopy(policy)
    old.model.keys_ahead = False
    pair = [policy, old] if policy.model.keys_ahead else [policy]
    row = {}
    for name, fn in (
        ("streamed_chunk_ms_b1", _streamed_ms),
        ("resent_window_chunk_ms_b1", _resent_window_ms),
        ("streamed_decoder_ms_b1", _streamed_decoder_ms),
    ):
        times = fn(pair, batch, image_size, runs)
        row[name] = times[0]
        if len(times) > 1:
            row[f"{name}_old_path"] = times[1]
    return row


def _interleaved_ms(calls: list, runs: int) -> list[float]:
    """Medians of each caller's `runs` calls, taken in turn (after one warm-up each)."""
    times = [[] for _ in calls]
    for r in range(runs + 1):
        for i, call in enumerate(calls):
            t0 = time.perf_counter()
            call()
            if r:
                times[i].append((time.perf_counter() - t0) * 1e3)
    return [round(statistics.median(t), 2) for t in times]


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


def _resent_window_ms(policies: list, batch: dict, image_size: int, runs: int) -> list[float]:
    """A whole sliding window per call (3 of its 4 frames sent before), each policy the same windows."""
    frames = [torch.rand(1, 3, image_size, image_size) for _ in range(runs + 8)]
    windows = [torch.stack(frames[t - 3 : t + 1], dim=1) for t in range(3, len(frames))]
    live = {"observation.state": batch["observation.state"], "task": batch["task"]}
    calls = []
    for policy in policies:
        policy.model.frame_memo.clear()
        each = iter(windows)
        calls.append(lambda p=policy, w=each: p.predict_action_chunk({**live, CAM: next(w)}))
    with torch.no_grad():
        return _interleaved_ms(calls, runs)


def _streamed_ms(policies: list, batch: dict, image_size: int, runs: int) -> list[float]:
    """A live call per new frame once the window is full, each policy the same frames."""
    frames = [torch.rand(1, 3, image_size, image_size) for _ in range(runs + 8)]
    live = {"observation.state": batch["observation.state"], "task": batch["task"]}
    calls = []
    with torch.no_grad():
        for policy in policies:
            each = iter(frames)
            policy.reset()
            for _ in range(3):  # fill the window
                policy.predict_action_chunk({**live, CAM: next(each)})
            calls.append(lambda p=policy, f=each: p.predict_action_chunk({**live, CAM: next(f)}))
        return _interleaved_ms(calls, runs)


def _streamed_decoder_ms(policies: list, batch: dict, image_size: int, runs: int) -> list[float]:
    """The decoder's share of a streamed call, from the window's kept per-frame projections (one new
    frame per call; its own share of the projection, the same on both paths, is not timed)."""
    model = policies[0].model
    with torch.no_grad():
        n = model.backbone.encode_frames(torch.rand(1, 1, 3, image_size, image_size)).shape[2]
    kept = [torch.randn(1, 1, 1, n, model.config.hidden_dim) for _ in range(runs + 8)]
    state, text = batch["observation.state"], batch["task"]

    def call(w, m):
        t = next(w)
        window = torch.cat(kept[t - 3 : t + 1], dim=1)
        keys = [("bench", i) for i in range(t - 3, t + 1)]
        return m.head.sample(*m.streamed_decoder_inputs(window, keys, text, state, None, batch))

    model.streamed_keys.clear()
    steps = [iter(range(3, len(kept))) for _ in policies]
    calls = [lambda w=w, m=p.model: call(w, m) for w, p in zip(steps, policies, strict=True)]
    with torch.no_grad():
        return _interleaved_ms(calls, runs)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--image-size", type=int, default=224)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--compile", action="store_true", help="also time the torch.compile'd golf decoder")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    preset = json.loads(PRESET.read_text())["policy"]["backbone"]
    narrow = json.loads(NARROW_PRESET.read_text())["policy"]["hidden_dim"]
    rows = [
        bench(f"cpu preset ({preset} + MiniLM)", preset, args.image_size, args.runs, args.compile),
        bench("tiny Qwen2.5-VL twin", "tiny:qwen2_5_vl", args.image_size, args.runs),
        bench("stride-32 MobileNetV2 + MiniLM (the preset before)", STRIDE32, args.image_size, args.runs),
        bench(
            f"cpu preset, narrow head (hidden_dim={narrow}, {NARROW_PRESET.name})",
            preset,
            args.image_size,
            args.runs,
            hidden_dim=narrow,
        ),
    ]
    cols = [
        "preset",
        "trainable_params",
        "checkpoint_MB",
        "decoder_gflop",
        "decoder_ms_b1",
        "decoder_ms_b8",
        "predict_chunk_ms_b1",
        "streamed_decoder_ms_b1",
        "streamed_decoder_ms_b1_old_path",
        "streamed_chunk_ms_b1",
        "streamed_chunk_ms_b1_old_path",
        "resent_window_chunk_ms_b1",
        "predict_chunk_ms_b8",
    ]
    print(" | ".join(cols))
    for r in rows:
        print(" | ".join(str(r.get(c, "-")) for c in cols))
    cpu, tiny, stride32, narrow_head = rows
    flow = flow_decoder(preset, args.image_size, args.runs)
    print(
        f"flow decoder b1 (CPU preset's memory): {flow['flow_decoder_ms_b1']} ms with the context's keys and "
        f"values kept across the Euler steps, {flow['flow_decoder_ms_b1_old_path']} ms projecting them at every "
        f"step (same run); {flow['flow_decoder_gflop']} GFLOP with them kept, {flow['flow_decoder_gflop_old_path']} without"
    )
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
                "chunk_ms_p50_old_path": cpu["streamed_chunk_ms_b1_old_path"],
                "golf_decoder_ms_p50": cpu["decoder_ms_b1"],
                "golf_decoder_streamed_ms_p50": cpu["streamed_decoder_ms_b1"],
                "golf_decoder_streamed_ms_p50_old_path": cpu["streamed_decoder_ms_b1_old_path"],
                "keys_ahead_decoder_speedup": round(
                    cpu["streamed_decoder_ms_b1_old_path"] / cpu["streamed_decoder_ms_b1"], 2
                ),
                "golf_decoder_gflop": cpu["decoder_gflop"],
                **({"golf_decoder_compiled_ms_p50": cpu["decoder_compiled_ms_b1"]} if args.compile else {}),
                **{k.replace("_ms_b1", "_ms_p50"): v for k, v in flow.items()},
                "narrow_golf_decoder_ms_p50": narrow_head["decoder_ms_b1"],
                "narrow_golf_decoder_streamed_ms_p50": narrow_head["streamed_decoder_ms_b1"],
                "narrow_golf_decoder_gflop": narrow_head["decoder_gflop"],
                "narrow_chunk_ms_p50": narrow_head["streamed_chunk_ms_b1"],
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

"""Per-family backbone encode latency and peak memory, and the full predict_action_chunk latency.

    python benchmarks/backbone_latency.py [--runs 10]            # every tiny twin on this machine
    python benchmarks/backbone_latency.py --real-size            # on a GPU: random-initialised
                                                                 # Qwen2.5-VL-3B/7B, Qwen3-VL-2B, bf16
    python benchmarks/backbone_latency.py --real-size --narrate  # and a 40-token narration each

Each family runs in its own subprocess so its peak memory (CPU: max RSS; GPU: max allocated) is its
own. The workload is one observation: two cameras x 4 frames + an instruction, batch 1, a 16-step
chunk. Real-size models are built from their architecture configs with random weights (the
architecture decides the cost, not the weights). With --narrate the backbone keeps its whole model
(model/narration.py; peak memory includes it) and a narration of `narration_max_tokens` (40) new
tokens is timed too (random weights never stop early). Speech at real size is not measured here: it
needs Qwen2.5-Omni's talker and token-to-wave architecture, which this script does not transcribe.
Last line: JSON with every figure.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time

TWINS = {
    # stride-32 MobileNetV2 (the CPU preset before 2026-12-18; ImageNet weights)
    "torchvision:mobilenet_v2": ("torchvision:mobilenet_v2", 224),
    "qwen2_5_vl": ("tiny:qwen2_5_vl", 224),
    "qwen3_vl": ("tiny:qwen3_vl", 224),
    "qwen2_5_omni": ("tiny:qwen2_5_omni", 224),
    "smolvlm": ("tiny:smolvlm", 224),
}
# Architecture of the released checkpoints, transcribed from their config.json files.
REAL = {
    "Qwen2.5-VL-3B": (
        "qwen2_5_vl",
        dict(
            hidden_size=2048,
            intermediate_size=11008,
            num_hidden_layers=36,
            num_attention_heads=16,
            num_key_value_heads=2,
        ),
        dict(
            depth=32,
            hidden_size=1280,
            intermediate_size=3420,
            num_heads=16,
            out_hidden_size=2048,
            window_size=112,
            fullatt_block_indexes=[7, 15, 23, 31],
        ),
    ),
    "Qwen2.5-VL-7B": (
        "qwen2_5_vl",
        dict(
            hidden_size=3584,
            intermediate_size=18944,
            num_hidden_layers=28,
            num_attention_heads=28,
            num_key_value_heads=4,
        ),
        dict(
            depth=32,
            hidden_size=1280,
            intermediate_size=3420,
            num_heads=16,
            out_hidden_size=3584,
            window_size=112,
            fullatt_block_indexes=[7, 15, 23, 31],
        ),
    ),
    "Qwen3-VL-2B": (
        "qwen3_vl",
        dict(
            hidden_size=2048,
            intermediate_size=6144,
            num_hidden_layers=28,
            num_attention_heads=16,
            num_key_value_heads=8,
            head_dim=128,
        ),
        dict(
            depth=24,
            hidden_size=1024,
            intermediate_size=4096,
            num_heads=16,
            out_hidden_size=2048,
            deepstack_visual_indexes=[5, 11, 17],
            num_position_embeddings=2304,
        ),
    ),
}


def _observation(image: int, device: str):
    import torch

    g = torch.Generator().manual_seed(0)
    batch = {f"observation.images.cam{i}": torch.rand(1, 3, image, image, generator=g) for i in (0, 1)}
    batch["observation.state"] = torch.zeros(1, 17)
    batch["task"] = ["pick up the red box and place it on the tray"]
    return {k: (v.to(device) if hasattr(v, "to") else v) for k, v in batch.items()}


def _features(image: int):
    from lerobot.configs.types import FeatureType, PolicyFeature

    inp = {f"observation.images.cam{i}": PolicyFeature(FeatureType.VISUAL, (3, image, image)) for i in (0, 1)}
    inp["observation.state"] = PolicyFeature(FeatureType.STATE, (17,))
    return inp, {"action": PolicyFeature(FeatureType.ACTION, (17,))}


def _real_size_policy(name: str, image: int, dtype: str, device: str, narrate: bool = False):
    """A Neon policy whose backbone is a random-initialised model of the real architecture."""

    from lerobot_policy_neon.configuration_neon import NeonConfig
    from lerobot_policy_neon.model.backbones import _hf_family_class
    from lerobot_policy_neon.modeling_neon import NeonPolicy

    family, text, vision = REAL[name]
    cls = _hf_family_class(family)
    inp, out = _features(image)
    cfg = NeonConfig(
        backbone=cls.tiny_id,
        image_size=image,
        device=device,
        backbone_dtype=dtype,
        input_features=inp,
        output_features=out,
        narrate=narrate,
    )
    tiny_cfg = cls.tiny_config
    cls.tiny_config = staticmethod(lambda proc: _scaled(tiny_cfg(proc), text, vision))
    try:
        policy = NeonPolicy(cfg)
    finally:
        cls.tiny_config = staticmethod(tiny_cfg)
    return policy.to(device).eval(), cfg  # backbone stays bf16, the decoder fp32


def _scaled(config, text: dict, vision: dict):
    for k, v in text.items():
        setattr(config.text_config, k, v)
    if getattr(config.text_config, "layer_types", None) is not None:  # one entry per decoder layer
        config.text_config.layer_types = ["full_attention"] * text["num_hidden_layers"]
    for k, v in vision.items():
        setattr(config.vision_config, k, v)
    return config


def measure_one(key: str, runs: int, real_size: bool, device: str = "cuda", narrate: bool = False) -> dict:
    import torch

    torch.set_num_threads(2)
    device = device if real_size else "cpu"
    if real_size:
        image = 224
        policy, cfg = _real_size_policy(key, image, "bfloat16", device, narrate)
    else:
        from lerobot_policy_neon.configuration_neon import NeonConfig
        from lerobot_policy_neon.modeling_neon import NeonPolicy

        backbone, image = TWINS[key]
        inp, out = _features(image)
        narrate = narrate and key != "torchvision:mobilenet_v2"  # no language model to narrate with
        cfg = NeonConfig(
            backbone=backbone,
            image_size=image,
            device="cpu",
            input_features=inp,
            output_features=out,
            narrate=narrate,
        )
        policy = NeonPolicy(cfg).eval()
    batch = _observation(image, device)

    def sync():
        if device == "cuda":
            torch.cuda.synchronize()

    frames = torch.stack([batch[k] for k in cfg.cameras], dim=1)[:, None].expand(
        -1, cfg.n_obs_frames, -1, -1, -1, -1
    )
    enc, full = [], []
    with torch.no_grad():
        for _ in range(runs + 2):
            sync()
            t = time.perf_counter()
            tokens, mask = policy.model.backbone(frames, batch["task"])
            sync()
            enc.append(time.perf_counter() - t)
            policy.reset()
            t = time.perf_counter()
            policy.predict_action_chunk(dict(batch))
            sync()
            full.append(time.perf_counter() - t)
    said = []
    if narrate:
        window = {
            **batch,
            **{k: batch[k][:, None].expand(-1, cfg.n_obs_frames, -1, -1, -1) for k in cfg.cameras},
        }
        for _ in range(max(3, runs // 2) + 1):
            sync()
            said.append(policy.narrate(window).seconds)
            sync()
    peak = (
        torch.cuda.max_memory_allocated() / 2**20
        if device == "cuda"
        else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    )
    return {
        "model": key,
        "family": policy.model.backbone.family,
        "hidden_size": policy.model.backbone.hidden_size,
        "tokens": int(mask.sum()),
        "encode_ms_p50": round(1e3 * statistics.median(enc[2:]), 1),
        "predict_chunk_ms_p50": round(1e3 * statistics.median(full[2:]), 1),
        "peak_mem_mb": round(peak),
        **({"narration_ms_p50": round(1e3 * statistics.median(said[1:]), 1)} if said else {}),
        "device": torch.cuda.get_device_name()
        if device == "cuda"
        else f"cpu ({torch.get_num_threads()} threads)",
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--real-size", action="store_true", help="random-initialised real sizes on a CUDA GPU")
    ap.add_argument("--device", default="cuda", help="--real-size only: cpu for a (slow) dry run of the path")
    ap.add_argument("--narrate", action="store_true", help="also time a narration (VLM families)")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(measure_one(args.one, args.runs, args.real_size, args.device, args.narrate)))
        return
    keys = list(REAL) if args.real_size else list(TWINS)
    rows = []
    for key in keys:
        cmd = [sys.executable, __file__, "--one", key, "--runs", str(args.runs)]
        cmd += ["--real-size", "--device", args.device] if args.real_size else []
        cmd += ["--narrate"] if args.narrate else []
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"{key}: failed\n{proc.stderr[-2000:]}", file=sys.stderr)
            continue
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        r = rows[-1]
        print(
            f"{key:<16} hidden {r['hidden_size']:>5}  tokens {r['tokens']:>4}  encode {r['encode_ms_p50']:>8.1f} ms  "
            f"chunk {r['predict_chunk_ms_p50']:>8.1f} ms  peak {r['peak_mem_mb']:>6} MB  "
            + (f"narration {r['narration_ms_p50']:>8.1f} ms  " if "narration_ms_p50" in r else "")
            + f"[{r['device']}]",
            flush=True,
        )
    print(
        json.dumps(
            {f"{r['model']}_predict_chunk_ms_p50": r["predict_chunk_ms_p50"] for r in rows} | {"rows": rows}
        )
    )


if __name__ == "__main__":
    main()

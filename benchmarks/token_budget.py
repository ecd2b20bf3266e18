"""Full vs pooled CNN tokens in the feature cache: held-out action error against disk and speed.

    python benchmarks/token_budget.py --dataset.root outputs/demo/sim_reach [--repo-id neon/sim_reach] [--steps 600]

Builds the CPU preset's cache with the MobileNetV2 map kept whole (`token_pool=1`) and average-pooled
2x2 (`token_pool=2`, 4x fewer tokens), trains the same decoder from each on 80% of the episodes and
scores the held-out 20%. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import torch

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.data.feature_cache import FeatureCache, build_feature_cache
from lerobot_policy_neon.evaluation.heldout import train_and_score


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--dataset.root", dest="root", type=Path, required=True)
    ap.add_argument("--repo-id", default="neon/sim_reach")
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--steps", type=int, default=600)
    args = ap.parse_args()
    torch.set_num_threads(2)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for pool in (1, 2):
            cfg = NeonConfig(
                backbone="torchvision:mobilenet_v2", image_size=args.image_size, device="cpu", token_pool=pool
            )
            t0 = time.perf_counter()
            cache = build_feature_cache(
                cfg, args.repo_id, args.root, Path(tmp) / f"pool{pool}", progress=False
            )
            build_s = time.perf_counter() - t0
            frames = FeatureCache(cache).layout.num_frames
            size = sum(p.stat().st_size for p in cache.glob("*.safetensors"))
            r = train_and_score(cache, args.steps, 16)
            rows.append(
                {
                    "token_pool": pool,
                    "bytes_per_frame": round(size / frames),
                    "build_s": round(build_s, 1),
                    **{k: r[k] for k in ("heldout_mse", "steps_per_s", "decoder_ms_p50_b1")},
                }
            )
    for r in rows:
        print(
            f"token_pool {r['token_pool']}: held-out MSE {r['heldout_mse']:.4f}, {r['bytes_per_frame'] / 1e3:.1f} kB/frame, "
            f"{r['steps_per_s']} train steps/s, decoder {r['decoder_ms_p50_b1']} ms"
        )
    print(
        json.dumps({f"pool{r['token_pool']}_{k}": v for r in rows for k, v in r.items() if k != "token_pool"})
    )


if __name__ == "__main__":
    main()

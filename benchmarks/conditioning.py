"""Golf head conditioning: chunk-query cross-attention vs attention pooling, same data and budget.

    python benchmarks/conditioning.py --cache <feature cache dir> [--steps 600]

Trains both variants of the CPU preset's decoder from a feature cache (e.g. the one `make demo`
builds in outputs/demo/cache) on the first 80% of episodes and reports the action MSE (normalised
units, all 16 chunk steps) on the held-out 20%, plus decoder latency. Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from lerobot_policy_neon.evaluation.heldout import train_and_score


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", type=Path, required=True)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--batch-size", type=int, default=16)
    args = ap.parse_args()
    torch.set_num_threads(2)
    rows = [
        train_and_score(args.cache, args.steps, args.batch_size, conditioning=c) for c in ("xattn", "pool")
    ]
    for r in rows:
        print(
            f"{r['conditioning']:6} held-out MSE {r['heldout_mse']:.4f}  params {r['trainable_params']:,}  "
            f"train {r['train_s']} s  decoder {r['decoder_ms_p50_b1']} ms"
        )
    print(
        json.dumps(
            {f"{r['conditioning']}_{k}": r[k] for r in rows for k in ("heldout_mse", "decoder_ms_p50_b1")}
            | {"steps": args.steps}
        )
    )


if __name__ == "__main__":
    main()

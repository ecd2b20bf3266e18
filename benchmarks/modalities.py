"""Sim success with and without the end-effector state and the head LiDAR, same data and budget.

    python benchmarks/modalities.py [--task push] [--episodes 100] [--steps 1000] [--eval-episodes 50]
    python benchmarks/modalities.py --quick      # tiny twin, a few steps: checks the pipeline

`push` places the block and its goal at a different distance every seed, so where things are in
depth matters. One set of scripted-expert episodes is recorded with both sensors; the CPU preset's
frozen backbone is cached once; four decoders train from the same cache with the same steps, batch
and seed: camera + proprio only, + EEF, + LiDAR, + both (the extra modalities required, no dropout).
Each is rolled out on the same held-out seeds with the sensors it was trained with. Prints success
with a 95% Wilson interval per variant; the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from lerobot_policy_neon.configuration_neon import NeonConfig  # noqa: E402
from lerobot_policy_neon.data.feature_cache import build_feature_cache  # noqa: E402
from lerobot_policy_neon.evaluation.chunked_rollout import rollout_episode  # noqa: E402
from lerobot_policy_neon.evaluation.heldout import train_from_cache  # noqa: E402
from lerobot_policy_neon.evaluation.intervals import wilson  # noqa: E402
from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402
from lerobot_policy_neon.sim.record import record_expert  # noqa: E402

PRESET = Path(__file__).resolve().parents[1] / "configs" / "cpu_demo.json"
VARIANTS = {
    "camera_proprio": {},
    "eef": {"use_eef_state": True, "eef_dropout": 0.0, "required_modalities": ["eef_state"]},
    "lidar": {"use_lidar": True, "lidar_dropout": 0.0, "required_modalities": ["lidar"]},
    "eef_lidar": {
        "use_eef_state": True,
        "use_lidar": True,
        "eef_dropout": 0.0,
        "lidar_dropout": 0.0,
        "required_modalities": ["eef_state", "lidar"],
    },
}


def run(args) -> dict:
    preset = json.loads(PRESET.read_text())["policy"]
    backbone = "tiny:torchvision" if args.quick else preset["backbone"]
    work = args.work
    data, cache = work / "data", work / "cache"
    shutil.rmtree(work, ignore_errors=True)
    repo = f"neon/sim_{args.task}_omni"
    counts = record_expert(
        data, args.task, args.episodes, image_size=args.image_size, seed=1000, repo_id=repo,
        eef_state=True, lidar=True,
    )  # fmt: skip
    print(counts, flush=True)
    build_feature_cache(
        NeonConfig(backbone=backbone, image_size=args.image_size, device="cpu"),
        repo,
        data,
        cache,
        progress=False,
    )
    env = NeonG1Env(task=args.task, image_size=args.image_size, eef_state=True, lidar=True)
    seeds = range(5000, 5000 + args.eval_episodes)
    out = {}
    for name, overrides in VARIANTS.items():
        trained = train_from_cache(cache, args.steps, args.batch_size, **overrides)
        chunk = trained.policy.config.chunk_size
        wins = [
            rollout_episode(
                trained.policy, trained.pre, trained.post, env, s, delay=0, horizon=chunk, rtc=False
            ).success
            for s in seeds
        ]
        lo, hi = wilson(sum(wins), len(wins))
        out[name] = {
            "pc_success": round(100 * statistics.mean(wins), 1),
            "ci95": [round(100 * lo, 1), round(100 * hi, 1)],
            "trainable_params": trained.policy.trainable_parameters(),
            "train_s": round(trained.train_s, 1),
        }
        print(name, json.dumps(out[name]), flush=True)
    env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="push")
    ap.add_argument("--episodes", type=int, default=100, help="expert episodes recorded")
    ap.add_argument("--steps", type=int, default=1000, help="optimizer steps per variant")
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--eval-episodes", type=int, default=50, help="held-out sim seeds per variant")
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--work", type=Path, default=Path("outputs/modalities"))
    ap.add_argument("--quick", action="store_true", help="tiny backbone twin, a few steps and episodes")
    args = ap.parse_args()
    if args.quick:
        args.episodes, args.steps, args.eval_episodes, args.image_size = 3, 3, 2, 64
    torch.set_num_threads(2)
    results = run(args)
    print(f"\n{'variant':<16}{'success':>10}{'95% interval':>16}{'params':>12}")
    for name, r in results.items():
        print(f"{name:<16}{r['pc_success']:>9.0f}%{str(r['ci95']):>16}{r['trainable_params']:>12,}")
    headline = {f"{name}_pc_success": r["pc_success"] for name, r in results.items()}
    print(json.dumps({"task": args.task, "steps": args.steps, "per_variant": results, **headline}))


if __name__ == "__main__":
    main()

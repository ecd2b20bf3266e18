"""Success in the sim through the whole deployment chain vs in-process, same checkpoint and seeds.

    python benchmarks/deploy_parity.py --cache outputs/head_compare/reach/cache [--steps 1000] [--episodes 30]
    python benchmarks/deploy_parity.py --policy.path outputs/demo/train/checkpoints/last/pretrained_model \
        --task reach --episodes 50 --encoding raw jpeg

Trains the golf head from a feature cache (as head_compare does) or takes a checkpoint, then runs
the same held-out seeds (a) in process (a chunk every 16 steps, as lerobot-eval) and (b) with
`neon deploy-sim`'s chain: NeonClient -> HTTP on loopback -> server -> policy -> safety layer, in
lockstep, once per frame encoding (JPEG is lossy; raw uint8 frames are not). Last line: JSON
with the success rates.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from lerobot_policy_neon.data.feature_cache import FeatureCache  # noqa: E402
from lerobot_policy_neon.evaluation.checkpoint import load_policy  # noqa: E402
from lerobot_policy_neon.evaluation.chunked_rollout import rollout_episode  # noqa: E402
from lerobot_policy_neon.evaluation.heldout import train_from_cache  # noqa: E402
from lerobot_policy_neon.serving.deploy_sim import deploy_sim  # noqa: E402
from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", type=Path, default=None, help="train a decoder from this feature cache")
    ap.add_argument("--policy.path", dest="policy_path", default=None, help="or evaluate this checkpoint")
    ap.add_argument("--task", default=None, help="sim task (default: the cache's dataset task)")
    ap.add_argument("--encoding", nargs="+", default=["jpeg"], choices=["jpeg", "png", "raw"])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=5000)
    args = ap.parse_args()
    torch.set_num_threads(2)
    if (args.cache is None) == (args.policy_path is None):
        raise SystemExit("give exactly one of --cache (train a decoder) or --policy.path (a checkpoint)")
    with tempfile.TemporaryDirectory() as tmp:
        if args.policy_path:
            ckpt, task = args.policy_path, args.task or "reach"
            policy, pre, post = load_policy(ckpt)
        else:
            task = args.task or FeatureCache(args.cache).identity["dataset"]["repo_id"].removeprefix(
                "neon/sim_"
            )
            trained = train_from_cache(args.cache, args.steps, 16)
            policy, pre, post, ckpt = trained.policy, trained.pre, trained.post, tmp
            for obj in (policy, pre, post):
                obj.save_pretrained(ckpt)
        env = NeonG1Env(task=task, image_size=policy.config.image_size)
        seeds = range(args.seed, args.seed + args.episodes)
        local = [rollout_episode(policy, pre, post, env, s, delay=0, horizon=16, rtc=False) for s in seeds]
        env.close()
        served = {
            enc: deploy_sim(ckpt, task, args.episodes, args.seed, encoding=enc) for enc in args.encoding
        }
    report = {
        "task": task,
        "episodes": args.episodes,
        "in_process_pc_success": round(100 * sum(r.success for r in local) / len(local), 1),
        **{f"deploy_sim_{enc}_pc_success": r["pc_success"] for enc, r in served.items()},
        **{f"deploy_sim_{enc}_safety_interventions": r["safety_interventions"] for enc, r in served.items()},
        **{
            f"deploy_sim_{enc}_request_latency_ms_p50": r["request_latency_ms_p50"]
            for enc, r in served.items()
        },
    }
    through = ", ".join(f"{enc} {r['pc_success']}%" for enc, r in served.items())
    print(
        f"{task}: in process {report['in_process_pc_success']}% vs through client/server/safety: {through} "
        f"on the same {args.episodes} seeds"
    )
    print(json.dumps(report))


if __name__ == "__main__":
    main()

"""Success in the sim through the whole deployment chain vs in-process, same checkpoint and seeds.

    python benchmarks/deploy_parity.py --cache outputs/head_compare/reach/cache [--steps 1000] [--episodes 30]

Trains the golf head from a feature cache (as head_compare does), saves the checkpoint, then runs
the same held-out seeds (a) in process (a chunk every 16 steps, as lerobot-eval) and (b) with
`neon deploy-sim`'s chain: NeonClient -> HTTP on loopback -> server -> policy -> safety layer, in
lockstep, JPEG frames. Last line: JSON with both success rates.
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
from lerobot_policy_neon.evaluation.chunked_rollout import rollout_episode  # noqa: E402
from lerobot_policy_neon.evaluation.heldout import train_from_cache  # noqa: E402
from lerobot_policy_neon.serving.deploy_sim import deploy_sim  # noqa: E402
from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", type=Path, required=True)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--seed", type=int, default=5000)
    args = ap.parse_args()
    torch.set_num_threads(2)
    task = FeatureCache(args.cache).identity["dataset"]["repo_id"].removeprefix("neon/sim_")
    trained = train_from_cache(args.cache, args.steps, 16)
    with tempfile.TemporaryDirectory() as ckpt:
        for obj in (trained.policy, trained.pre, trained.post):
            obj.save_pretrained(ckpt)
        env = NeonG1Env(task=task, image_size=trained.policy.config.image_size)
        seeds = range(args.seed, args.seed + args.episodes)
        local = [
            rollout_episode(trained.policy, trained.pre, trained.post, env, s, delay=0, horizon=16, rtc=False)
            for s in seeds
        ]
        env.close()
        served = deploy_sim(ckpt, task, args.episodes, args.seed)
    report = {
        "task": task,
        "episodes": args.episodes,
        "in_process_pc_success": round(100 * sum(r.success for r in local) / len(local), 1),
        "deploy_sim_pc_success": served["pc_success"],
        "deploy_sim_safety_interventions": served["safety_interventions"],
        "deploy_sim_request_latency_ms_p50": served["request_latency_ms_p50"],
    }
    print(
        f"{task}: in process {report['in_process_pc_success']}% vs through client/server/safety "
        f"{report['deploy_sim_pc_success']}% on the same {args.episodes} seeds"
    )
    print(json.dumps(report))


if __name__ == "__main__":
    main()

"""Scripted-expert success rate per task and control mode, on seeded episodes.

    python benchmarks/expert_success.py [--episodes 50] [--modes arms_only whole_body]

The expert (mink differential IK) must solve every task in at least 95% of seeded episodes.
Last line: JSON with the success rate per task and mode.
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from tqdm import tqdm  # noqa: E402

from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402
from lerobot_policy_neon.sim.expert import ScriptedExpert  # noqa: E402
from lerobot_policy_neon.sim.tasks import TASKS  # noqa: E402


def success_rate(task: str, mode: str, episodes: int) -> float:
    env = NeonG1Env(task=task, control_mode=mode, image_size=32)
    expert = ScriptedExpert(env.model, mode, 0.1)
    wins = 0
    for seed in tqdm(range(episodes), desc=f"{task}/{mode}", leave=False):
        env.reset(seed=seed)
        expert.reset(env.data)
        for _ in range(env.task_obj.max_steps):
            _, _, done, _, info = env.step(expert.act(env.data, env.task_obj))
            if done:
                break
        wins += bool(info["is_success"])
    return wins / episodes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--modes", nargs="+", default=["arms_only", "whole_body"])
    args = ap.parse_args()
    rates = {}
    for mode in args.modes:
        for task, cls in TASKS.items():
            if mode == "whole_body" and not cls.whole_body_ok:
                continue
            rates[f"{task}/{mode}"] = success_rate(task, mode, args.episodes)
            print(
                f"{task:11} {mode:11} {100 * rates[f'{task}/{mode}']:5.1f}% of {args.episodes} seeds",
                flush=True,
            )
    print(json.dumps({f"expert_success_pct.{k}": round(100 * v, 1) for k, v in rates.items()}))


if __name__ == "__main__":
    main()

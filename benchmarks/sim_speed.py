"""Simulation speed: raw physics steps/s, and policy-rate env steps/s with one camera rendered.

    python benchmarks/sim_speed.py [--task push_object] [--image-size 128] [--steps 200]

Raw physics, the env at policy rate holding still with one camera rendered, and the env driven by
the scripted expert (what recording costs). Real-time factor = simulated seconds per wall-clock
second. Medians over 3 runs; last line JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="push_object")
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--control-mode", default="arms_only")
    args = ap.parse_args()
    env = NeonG1Env(task=args.task, control_mode=args.control_mode, image_size=args.image_size)
    obs, _ = env.reset(seed=0)
    hold = obs["agent_pos"].copy()
    if args.control_mode != "whole_body":
        hold[-3:] = 0.0
    dt = env.model.opt.timestep
    from lerobot_policy_neon.sim.expert import ExpertActor

    expert = ExpertActor(env)
    physics, policy_rate, expert_rate = [], [], []
    for _ in range(3):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(args.steps * env.n_substeps):
            mujoco.mj_step(env.model, env.data)
        physics.append(args.steps * env.n_substeps / (time.perf_counter() - t0))
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            env.step(hold)
        policy_rate.append(args.steps / (time.perf_counter() - t0))
        n, t0 = 0, time.perf_counter()
        while n < args.steps:  # expert episodes back to back, as a recording runs them
            obs, _ = env.reset(seed=n)
            expert.reset(env)
            for _ in range(env.task_obj.max_steps):
                obs, _, done, _, _ = env.step(expert.act(env, obs))
                n += 1
                if done or n >= args.steps:
                    break
        expert_rate.append(n / (time.perf_counter() - t0))
    phys, rate = statistics.median(physics), statistics.median(policy_rate)
    exp_rate = statistics.median(expert_rate)
    fps = 1.0 / (dt * env.n_substeps)
    print(
        f"task {args.task}, {args.control_mode}, timestep {dt * 1e3:.1f} ms, {env.n_substeps} substeps per "
        f"{fps:.0f} Hz control step, camera {args.image_size}x{args.image_size}"
    )
    print(f"physics: {phys:,.0f} steps/s (real-time factor {phys * dt:.1f}x)")
    print(f"env at policy rate with rendering: {rate:.1f} steps/s (real-time factor {rate / fps:.1f}x)")
    print(
        f"env driven by the scripted expert: {exp_rate:.1f} steps/s (real-time factor {exp_rate / fps:.1f}x)"
    )
    print(
        json.dumps(
            {
                "physics_steps_per_s": round(phys),
                "physics_rtf": round(phys * dt, 2),
                "env_steps_per_s": round(rate, 1),
                "env_rtf": round(rate / fps, 2),
                "expert_env_steps_per_s": round(exp_rate, 1),
                "image_size": args.image_size,
                "task": args.task,
                "control_hz": round(fps),
            }
        )
    )


if __name__ == "__main__":
    main()

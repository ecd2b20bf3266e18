"""Serve a checkpoint over HTTP and drive the sim G1 through NeonClient and the safety layer.

    python examples/serve_and_client.py --policy.path outputs/example_sim/train/checkpoints/last/pretrained_model

The same loop runs on a robot with the server on a GPU machine: replace the sim with your robot's
observations and commands, and point the client at `neon serve --host 0.0.0.0 --token ...`.
"""

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from lerobot_policy_neon.evaluation.checkpoint import load_policy  # noqa: E402
from lerobot_policy_neon.g1.safety import SafetyConfig, SafetyLayer  # noqa: E402
from lerobot_policy_neon.serving.background import ServerThread  # noqa: E402
from lerobot_policy_neon.serving.client import NeonClient  # noqa: E402
from lerobot_policy_neon.serving.server import PolicyWorker, build_app  # noqa: E402
from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy.path", dest="policy_path", required=True)
    ap.add_argument("--task", default="reach")
    ap.add_argument("--steps", type=int, default=40)
    args = ap.parse_args()
    policy, pre, post = load_policy(args.policy_path)
    env = NeonG1Env(task=args.task, image_size=policy.config.image_size)
    with ServerThread(build_app(PolicyWorker(policy, pre, post, args.policy_path))) as server:  # `neon serve`
        obs, _ = env.reset(seed=0)
        client = NeonClient(server.url, task=env.task_description, lockstep=True, timeout_s=30)
        safety = SafetyLayer(client.names, SafetyConfig(fps=env.metadata["render_fps"]))
        safety.reset(obs["agent_pos"] * [not n.startswith("loco.") for n in client.names])
        for k in range(args.steps):
            t = k / env.metadata["render_fps"]
            client.observe(t, obs["pixels"], obs["agent_pos"])
            obs, _, done, _, info = env.step(safety.step(client.action(t), t).astype("float32"))
            if done:
                break
        client.close()
    print(
        f"{k + 1} steps, success={info['is_success']}, chunks={len(client.latencies_s)}, "
        f"safety interventions={len(safety.interventions)}, client errors={len(client.errors)}"
    )


if __name__ == "__main__":
    main()

"""Record expert demonstrations in the G1 sim, train Neon with lerobot-train, evaluate with lerobot-eval.

    python examples/train_and_eval_in_sim.py                       # tiny twin, a minute on a CPU
    python examples/train_and_eval_in_sim.py --backbone torchvision:mobilenet_v2_s16 --episodes 150 --steps 2000

Prints the checkpoint path and the success rate.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

from lerobot_policy_neon.sim.record import record_expert


def cli(name: str, *args: str) -> None:
    subprocess.run([str(Path(sys.executable).with_name(name)), *args], check=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("outputs/example_sim"))
    ap.add_argument("--task", default="reach")
    ap.add_argument("--backbone", default="tiny:torchvision")
    ap.add_argument("--image-size", type=int, default=64)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--eval-episodes", type=int, default=2)
    args = ap.parse_args()
    data, train = args.out / "data", args.out / "train"
    print(
        record_expert(
            data, args.task, args.episodes, image_size=args.image_size, seed=0, repo_id="neon/example"
        )
    )
    cli(
        "lerobot-train",
        "--policy.type=neon",
        f"--policy.backbone={args.backbone}",
        f"--policy.image_size={args.image_size}",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--dataset.repo_id=neon/example",
        f"--dataset.root={data}",
        "--dataset.video_backend=pyav",
        f"--steps={args.steps}",
        "--batch_size=8",
        f"--save_freq={args.steps}",
        f"--output_dir={train}",
        "--num_workers=0",
        "--wandb.enable=false",
    )
    ckpt = train / "checkpoints" / "last" / "pretrained_model"
    cli(
        "lerobot-eval",
        f"--policy.path={ckpt}",
        "--env.type=neon_g1",
        f"--env.task={args.task}",
        f"--env.image_size={args.image_size}",
        f"--eval.n_episodes={args.eval_episodes}",
        f"--eval.batch_size={args.eval_episodes}",
        f"--output_dir={args.out / 'eval'}",
        "--policy.device=cpu",
    )
    overall = json.loads((args.out / "eval" / "eval_info.json").read_text())["overall"]
    print(f"checkpoint: {ckpt}\nsuccess: {overall['pc_success']:.0f}% over {overall['n_episodes']} episodes")


if __name__ == "__main__":
    main()

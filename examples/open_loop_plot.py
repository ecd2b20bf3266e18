"""Open-loop evaluation of a checkpoint on recorded episodes: metrics per joint/group and PNG plots.

    python examples/open_loop_plot.py --policy.path outputs/example_sim/train/checkpoints/last/pretrained_model \
        --dataset.root outputs/example_sim/data
"""

import argparse
import json

from lerobot_policy_neon.evaluation.open_loop import open_loop_eval


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy.path", dest="policy_path", required=True)
    ap.add_argument("--dataset.repo_id", dest="repo_id", default="neon/example")
    ap.add_argument("--dataset.root", dest="root", required=True)
    ap.add_argument("--out", default="outputs/example_open_loop")
    args = ap.parse_args()
    report = open_loop_eval(args.policy_path, args.repo_id, args.root, [0], 8, args.out)
    print(json.dumps(report["per_group"], indent=2))
    print(f"plots: {args.out}")


if __name__ == "__main__":
    main()

"""The suite's acceptance test: expert, blind, language-blind, still and chance per task.

    python benchmarks/suite_baselines.py [--episodes 50] [--suite g1_all] [--classic] [--workers 2]

Held-out seeds 100000+ (no recording uses them). `--classic` adds the five earlier tasks, to show
what they let a policy get away with. Exit status 1 when a suite task fails the acceptance test.
Last line: {"tasks": {"<task>": {"axis", "expert", "blind", "language_blind", "still", "chance"}}}.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from lerobot_policy_neon.evaluation.suite_baselines import KINDS, measure  # noqa: E402
from lerobot_policy_neon.sim.suites import ALL, suite_tasks  # noqa: E402
from lerobot_policy_neon.sim.tasks import CLASSIC_TASKS  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--suite", default=ALL, help="a suite (g1_spatial, ...), g1_all, or one task")
    ap.add_argument("--classic", action="store_true", help="also measure the five earlier tasks")
    ap.add_argument("--first-seed", type=int, default=100_000)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--control-mode", default="arms_only")
    args = ap.parse_args()
    tasks = suite_tasks(args.suite) + ([t.name for t in CLASSIC_TASKS] if args.classic else [])
    rows = measure(tasks, args.episodes, args.first_seed, KINDS, args.control_mode, args.workers)
    print(
        f"\n{args.episodes} held-out seeds per cell ({args.first_seed}+), success with 95% Wilson intervals"
    )
    head = f"| task | axis | {' | '.join(KINDS)} | chance | accepted |"
    print(head + "\n|" + "---|" * (head.count("|") - 1))
    for task, r in rows.items():
        cells = [f"{r[k]:.0%} [{r['ci95'][k][0]:.0%}-{r['ci95'][k][1]:.0%}]" for k in KINDS]
        verdict = "yes" if r["accepted"] else "NO: " + "; ".join(r["problems"])
        print(f"| {task} | {r['axis']} | {' | '.join(cells)} | {r['chance']:.0%} | {verdict} |")
    summary = {
        "tasks": {
            t: {"axis": r["axis"], **{k: round(r[k], 3) for k in KINDS}, "chance": round(r["chance"], 3)}
            for t, r in rows.items()
        }
    }
    print(json.dumps(summary))
    suite = set(suite_tasks(args.suite))
    return 0 if all(r["accepted"] for t, r in rows.items() if t in suite) else 1


if __name__ == "__main__":
    sys.exit(main())

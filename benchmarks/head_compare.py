"""Golf (regression) vs flow-matching DiT head on the same sim data, backbone cache and budget.

    python benchmarks/head_compare.py [--tasks reach push push_color lift_box] [--steps 1000]
    python benchmarks/head_compare.py --quick      # tiny twin, a few steps: checks the pipeline

Per task: record scripted-expert episodes, cache the CPU preset's frozen backbone once, train each
head from the cache with the same steps/batch/seed, then roll both out in the sim on the same
held-out seeds under three schedules:
  sync     - a new 16-step chunk every 16 steps, no latency (what lerobot-eval does),
  async    - chunks switch every `horizon` steps, the next one computed `delay` steps early,
  async+rtc - the same, the new chunk continuing the old one's unexecuted prefix (RTC).
Prints success per task and schedule, decoder latency per chunk, and the chunk-boundary jump and
jerk with and without RTC. Last line: JSON with the headline figures.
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
from lerobot_policy_neon.evaluation.chunked_rollout import rollout_episode, smoothness  # noqa: E402
from lerobot_policy_neon.evaluation.heldout import decoder_latency_ms, train_from_cache  # noqa: E402
from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402
from lerobot_policy_neon.sim.record import record_expert  # noqa: E402

PRESET = Path(__file__).resolve().parents[1] / "configs" / "cpu_demo.json"
HEADS = ("golf", "flow")


def _schedules(delay: int, horizon: int, chunk: int) -> dict[str, dict]:
    return {
        "sync": {"delay": 0, "horizon": chunk, "rtc": False},
        "async": {"delay": delay, "horizon": horizon, "rtc": False},
        "async_rtc": {"delay": delay, "horizon": horizon, "rtc": True},
    }


def run_task(task: str, args, work: Path) -> dict:
    preset = json.loads(PRESET.read_text())["policy"]
    backbone = "tiny:torchvision" if args.quick else preset["backbone"]
    image = args.image_size
    data, cache = work / task / "data", work / task / "cache"
    shutil.rmtree(work / task, ignore_errors=True)
    record_expert(data, task, args.episodes, image_size=image, seed=1000, repo_id=f"neon/sim_{task}")
    build_feature_cache(
        NeonConfig(backbone=backbone, image_size=image, device="cpu"), f"neon/sim_{task}", data, cache
    )
    env = NeonG1Env(task=task, image_size=image)
    seeds = range(5000, 5000 + args.eval_episodes)
    out = {}
    for head in HEADS:
        trained = train_from_cache(cache, args.steps, args.batch_size, head_type=head)
        row = {
            "train_s": round(trained.train_s, 1),
            "trainable_params": trained.policy.trainable_parameters(),
            "decoder_ms_per_chunk": round(decoder_latency_ms(trained), 2),
        }
        for name, sched in _schedules(args.delay, args.horizon, trained.policy.config.chunk_size).items():
            rolls = [
                rollout_episode(trained.policy, trained.pre, trained.post, env, s, **sched) for s in seeds
            ]
            row[f"{name}_pc_success"] = round(100 * statistics.mean(r.success for r in rolls), 1)
            if name != "sync":
                row[name] = {k: round(v, 4) for k, v in smoothness(rolls, env.metadata["render_fps"]).items()}
        out[head] = row
        print(task, head, json.dumps(row), flush=True)
    env.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["reach", "push", "push_color", "lift_box"])
    ap.add_argument("--episodes", type=int, default=100, help="expert episodes recorded per task")
    ap.add_argument("--steps", type=int, default=1000, help="optimizer steps per head")
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--eval-episodes", type=int, default=30, help="held-out sim seeds per schedule")
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--delay", type=int, default=2, help="simulated inference latency, control steps")
    ap.add_argument("--horizon", type=int, default=8, help="steps executed per chunk in async mode")
    ap.add_argument("--work", type=Path, default=Path("outputs/head_compare"))
    ap.add_argument("--quick", action="store_true", help="tiny backbone twin, a few steps and episodes")
    args = ap.parse_args()
    if args.quick:
        args.episodes, args.steps, args.eval_episodes, args.image_size = 4, 5, 2, 64
        args.tasks = args.tasks[:1]
    torch.set_num_threads(2)
    results = {task: run_task(task, args, args.work) for task in args.tasks}

    print(
        f"\n{'task':<11}{'head':<6}{'sync':>7}{'async':>7}{'+rtc':>7}{'jump':>8}{'+rtc':>8}{'ms/chunk':>10}"
    )
    for task, heads in results.items():
        for head, r in heads.items():
            print(
                f"{task:<11}{head:<6}{r['sync_pc_success']:>6.0f}%{r['async_pc_success']:>6.0f}%"
                f"{r['async_rtc_pc_success']:>6.0f}%{r['async']['boundary_jump_rad']:>8.3f}"
                f"{r['async_rtc']['boundary_jump_rad']:>8.3f}{r['decoder_ms_per_chunk']:>10.1f}"
            )
    headline = {}
    for head in HEADS:
        rows = [results[t][head] for t in results]
        headline[f"{head}_sync_pc_success_mean"] = round(
            statistics.mean(r["sync_pc_success"] for r in rows), 1
        )
        headline[f"{head}_decoder_ms_per_chunk"] = rows[0]["decoder_ms_per_chunk"]
        for name in ("async", "async_rtc"):
            headline[f"{head}_{name}_boundary_jump_rad"] = round(
                statistics.mean(r[name]["boundary_jump_rad"] for r in rows), 4
            )
    print(json.dumps({"per_task": results, **headline}))


if __name__ == "__main__":
    main()

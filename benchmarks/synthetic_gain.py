"""DreamGen-style experiment in the sim: do IDM-labelled, physics-filtered synthetic episodes help?

    python benchmarks/synthetic_gain.py [--task push] [--seed-demos 20] [--generated 100] [--steps 1000]
    python benchmarks/synthetic_gain.py --quick     # tiny budget: checks the pipeline end to end

1. K seed expert demos of one task in the default scene (`neon synth generate`, no variations).
2. M episodes rendered in new variations (table colours, light, camera tilt, object colours,
   workspace shift, distractors); their actions are withheld from everything below except the
   oracle arm and the IDM error measurement.
3. An inverse dynamics model trained on the K seed demos only labels the M episodes.
4. The physics filter replays the labels in each episode's scene and keeps the ones that pass.
5. Neon (CPU preset, golf head, from the feature cache) is trained with the same steps on
   (a) the K demos, (b) K + the accepted IDM-labelled episodes, (c, --oracle) K + all M with their
   true actions, and evaluated in held-out variations (seeds no dataset used).
Last line: JSON with the headline figures.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402
import yaml  # noqa: E402

from lerobot_policy_neon.configuration_neon import NeonConfig  # noqa: E402
from lerobot_policy_neon.data.feature_cache import build_feature_cache  # noqa: E402
from lerobot_policy_neon.evaluation.chunked_rollout import rollout_episode  # noqa: E402
from lerobot_policy_neon.evaluation.heldout import train_from_cache  # noqa: E402
from lerobot_policy_neon.evaluation.intervals import wilson  # noqa: E402
from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402
from lerobot_policy_neon.synth.generate import generate  # noqa: E402
from lerobot_policy_neon.synth.idm import label_dataset, train_idm  # noqa: E402
from lerobot_policy_neon.synth.validate import validate  # noqa: E402

SPEC = Path(__file__).resolve().parents[1] / "configs" / "synth" / "push_varied.yaml"
VARIATIONS = yaml.safe_load(SPEC.read_text())["variations"]  # the shipped spec's variations


def _spec(path: Path, name: str, task: str, n: int, seed: int, image: int, variations: dict | None) -> Path:
    spec = {"name": name, "seed": seed, "image_size": image, "tasks": [{"task": task, "episodes": n}]}
    if variations:
        spec["variations"] = variations
    path.write_text(yaml.safe_dump(spec))
    return path


def _merge(roots: list[Path], out: Path, repo_id: str) -> Path:
    from lerobot.datasets.aggregate import aggregate_datasets

    repo_ids = [
        json.loads((r / "meta" / "info.json").read_text()).get("repo_id", f"neon/{r.name}") for r in roots
    ]
    aggregate_datasets(repo_ids=repo_ids, aggr_repo_id=repo_id, roots=roots, aggr_root=out)
    return out


def train_and_eval(name, data: Path, work: Path, args, backbone: str, eval_seeds) -> dict:
    cache = work / f"cache_{name}"
    shutil.rmtree(cache, ignore_errors=True)
    build_feature_cache(
        NeonConfig(backbone=backbone, image_size=args.image_size, device="cpu"), f"neon/{name}", data, cache
    )
    trained = train_from_cache(cache, args.steps, args.batch)
    env = NeonG1Env(task=args.task, image_size=args.image_size, variations=VARIATIONS)
    chunk = trained.policy.config.chunk_size
    with torch.no_grad():
        wins = sum(
            rollout_episode(
                trained.policy, trained.pre, trained.post, env, s, delay=0, horizon=chunk, rtc=False
            ).success
            for s in eval_seeds
        )
    env.close()
    n = len(eval_seeds)
    lo, hi = wilson(wins, n)
    info = json.loads((data / "meta" / "info.json").read_text())
    return {
        "train_episodes": info["total_episodes"],
        "train_frames": info["total_frames"],
        "success": wins / n,
        "ci95": [round(lo, 3), round(hi, 3)],
        "train_s": round(trained.train_s, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="push")
    ap.add_argument("--seed-demos", type=int, default=20)
    ap.add_argument("--generated", type=int, default=100)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--idm-steps", type=int, default=1500)
    ap.add_argument("--gap", type=int, default=4)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--oracle", action="store_true", help="also train on K + M with the true actions")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--work", default="outputs/synthetic_gain")
    args = ap.parse_args()
    backbone = "torchvision:mobilenet_v2"
    if args.quick:
        args.seed_demos, args.generated, args.steps, args.idm_steps, args.eval_episodes = 3, 4, 5, 20, 2
        args.image_size, backbone = 64, "tiny:torchvision"
    work = Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    seed_spec = _spec(work / "seed.yaml", "seed", args.task, args.seed_demos, 1, args.image_size, None)
    gen_spec = _spec(
        work / "gen.yaml", "generated", args.task, args.generated, 2, args.image_size, VARIATIONS
    )
    seed_ds, gen_ds = work / "seed", work / "generated"
    generate(seed_spec, seed_ds, workers=args.workers)
    generate(gen_spec, gen_ds, workers=args.workers)
    idm = train_idm(seed_ds, work / "idm", gap=args.gap, steps=args.idm_steps, pretrained=not args.quick)
    labelled = label_dataset(work / "idm", gen_ds, work / "generated_idm")
    report = validate(work / "generated_idm", work / "generated_ok")
    eval_seeds = list(range(90_000, 90_000 + args.eval_episodes))
    arms = {
        "seed_only": seed_ds,
        "seed_plus_synthetic": _merge([seed_ds, work / "generated_ok"], work / "mix", "neon/mix"),
    }
    if args.oracle:
        arms["seed_plus_generated_true_actions"] = _merge(
            [seed_ds, gen_ds], work / "mix_oracle", "neon/mix_oracle"
        )
    results = {
        name: train_and_eval(name, data, work, args, backbone, eval_seeds) for name, data in arms.items()
    }
    print(
        f"\n{args.task}: K={args.seed_demos} seed demos, M={args.generated} generated, {args.eval_episodes} held-out variation episodes"
    )
    print(
        f"IDM action MAE vs withheld truth: {labelled['action_mae_vs_withheld_truth']:.4f} rad (gap {args.gap})"
    )
    print(
        f"physics filter yield: {report['yield']:.0%} ({report['accepted']}/{report['episodes']}), reasons {report['reasons']}"
    )
    print(f"{'arm':34s} {'episodes':>8s} {'success':>8s}  95% CI")
    for name, r in results.items():
        print(
            f"{name:34s} {r['train_episodes']:8d} {r['success']:8.0%}  [{r['ci95'][0]:.0%}, {r['ci95'][1]:.0%}]"
        )
    gain = results["seed_plus_synthetic"]["success"] - results["seed_only"]["success"]
    print(
        json.dumps(
            {
                "task": args.task,
                "seed_demos": args.seed_demos,
                "generated": args.generated,
                "idm_action_mae_rad": round(labelled["action_mae_vs_withheld_truth"], 4),
                "idm_train_pairs": idm["pairs"],
                "filter_yield": round(report["yield"], 3),
                "filter_reasons": report["reasons"],
                **{f"success_{k}": v["success"] for k, v in results.items()},
                "success_gain_points": round(100 * gain, 1),
                "eval_episodes": args.eval_episodes,
            }
        )
    )


if __name__ == "__main__":
    main()

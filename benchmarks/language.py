"""Language grounding on the suite: does Neon do what the instruction says?

    python benchmarks/language.py [--suites g1_object g1_goal g1_long] [--episodes 100] [--steps 2000]
                                  [--eval-episodes 50] [--fusion query+film] [--out outputs/language]
                                  [--preset configs/cpu_demo.json] [--train-seeds 1000 [1001 ...]]
                                  [--settle-steps 3]
    python benchmarks/language.py --quick   # tiny twins (CNN and video-language families): the path only

Per suite: one multi-task dataset of scripted-expert episodes (`neon sim record --every-instruction`:
each scene once per thing its instruction could name; seeds from 1000),
the feature cache, one Neon policy (CPU preset) trained with the unchanged `lerobot-train`, then on
held-out seeds (5000+) for each task: success with the recorded phrasings, with held-out phrasings,
counterfactual swaps (same scene, the instruction names something else: success at the named one and
the follow rate), whether the first object engaged is the named one (`chose_named`, where each
alternative is an object: listening apart from doing), and a nonsense instruction (recorded). Beside them, on the same seeds: the scripted
expert, the language-blind expert and chance. With several training seeds each seed trains its own
policy on the same recording and cache; the table shows means over seeds, each seed's success and the
Wilson interval of the pooled episodes. A finished suite's (and seed's) report is kept and skipped on a rerun;
a kept recording is reused only if the sim's code (the tasks and their experts) and the scenes per
task are those it was recorded with, else it is recorded again (and its cache rebuilt).
Last line: {"tasks": {"<task>": {"success", "heldout_phrasing", "follow_rate", ["chose_named",] "expert",
"language_blind", "chance"}}, "train_minutes": <the longest suite's cache + training>}.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from lerobot_policy_neon.evaluation.language_eval import pool_training_seeds  # noqa: E402
from lerobot_policy_neon.sim.suites import suite_tasks  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "configs" / "cpu_demo.json"
BIN = Path(sys.executable).parent
TRAIN_SEED, EVAL_SEED = 1000, 5000
QUICK_FAMILIES = ("tiny:torchvision", "tiny:qwen2_5_vl", "tiny:smolvlm")


def recording_stamp(episodes: int) -> dict:
    """What a recording was made with: the sim's code (tasks, experts, physics), scenes per task, seed."""
    sources = sorted((ROOT / "lerobot_policy_neon" / "sim").rglob("*.py"))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:16]
    return {"sim_sha256": digest, "episodes": episodes, "seed": TRAIN_SEED}


def kept_recording_is_current(data: Path, stamp: dict) -> bool:
    made_with = data / "recorded_with.json"
    return made_with.is_file() and json.loads(made_with.read_text()) == stamp


def _policy_args(backbone: str, quick: bool, fusion: str, preset: Path) -> list[str]:
    if not quick:
        return [f"--config_path={preset}", f"--policy.language_fusion={fusion}"]
    return [
        "--policy.type=neon",
        f"--policy.backbone={backbone}",
        "--policy.image_size=64",
        "--policy.hidden_dim=64",
        "--policy.n_heads=4",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--batch_size=4",
        "--num_workers=0",
        "--wandb.enable=false",
        f"--policy.language_fusion={fusion}",
    ]


def run_name(suite: str, backbone: str, args, seed: int) -> str:
    """One run's name, shared by its report and its checkpoint: suite, backbone, fusion, steps, and
    the preset, the recording's settle steps and the seed where they are not the defaults."""
    return (
        f"{suite}_{backbone.replace(':', '_')}_{args.fusion}_steps{args.steps}"
        + ("" if args.preset == PRESET else f"_{args.preset.stem}")
        + settled(args)
        + ("" if seed == TRAIN_SEED else f"_seed{seed}")
    )


def settled(args) -> str:
    """The name suffix of a recording made with other than the recorder's settle steps."""
    return "" if args.settle_steps is None else f"_settle{args.settle_steps}"


def train_suite(suite: str, backbone: str, args, seed: int) -> tuple[Path, float]:
    from lerobot_policy_neon.configuration_neon import NeonConfig
    from lerobot_policy_neon.data.feature_cache import build_feature_cache
    from lerobot_policy_neon.sim.record import record_suite

    image = 64 if args.quick else args.policy["image_size"]
    tag = f"{suite}{settled(args)}_{backbone.replace(':', '_')}"
    data, cache, train = (
        args.out / f"data_{suite}_{image}{settled(args)}",
        args.out / f"cache_{tag}",
        args.out / f"train_{run_name(suite, backbone, args, seed)}",
    )
    repo = f"neon/{suite}"
    stamp = recording_stamp(args.episodes)
    if data.is_dir() and not kept_recording_is_current(data, stamp):
        print(f"{data}: recorded with other sim code or settings; recording it again, rebuilding its cache")
        shutil.rmtree(data)
        for built in args.out.glob(f"cache_{suite}{settled(args)}_*"):  # every family's cache of it
            if settled(args) or not built.name.startswith(f"cache_{suite}_settle"):  # not another recording's
                shutil.rmtree(built)
    if not (data / "meta" / "info.json").is_file():
        record_suite(
            suite,
            args.episodes,
            data,
            image_size=image,
            seed=TRAIN_SEED,
            repo_id=repo,
            every_instruction=True,
            settle_steps=args.settle_steps,
        )
        (data / "recorded_with.json").write_text(json.dumps(stamp))
    cache_s = 0.0  # the cache's build time counts, also when a kept cache is reused
    train_args = _policy_args(backbone, args.quick, args.fusion, args.preset)
    root = data
    if backbone == "tiny:torchvision" or not args.quick:
        if args.quick:
            cfg = NeonConfig(backbone=backbone, image_size=image, hidden_dim=64, n_heads=4, device="cpu")
        else:
            cfg = NeonConfig(**{k: v for k, v in args.policy.items() if k != "type"})
        timing = cache / "build_seconds.json"  # kept only for a cache built in one go
        fresh = not cache.is_dir() or not any(cache.iterdir())
        t0 = time.perf_counter()
        build_feature_cache(cfg, repo, data, cache)
        if fresh:
            timing.write_text(json.dumps({"seconds": time.perf_counter() - t0}))
        if timing.is_file():
            cache_s = json.loads(timing.read_text())["seconds"]
        else:
            print(f"{cache}: resumed or older cache, build time unknown; train_minutes is training only")
        train_args.append(f"--policy.feature_cache={cache}")
        root = cache / "dataset"
    t0 = time.perf_counter()
    shutil.rmtree(train, ignore_errors=True)
    cmd = [
        str(BIN / "lerobot-train"),
        *train_args,
        f"--dataset.repo_id={repo}",
        f"--dataset.root={root}",
        "--dataset.video_backend=pyav",
        f"--steps={args.steps}",
        f"--save_freq={args.steps}",
        f"--policy.scheduler_warmup_steps={min(100, args.steps // 10)}",
        f"--policy.scheduler_decay_steps={args.steps}",
        f"--output_dir={train}",
        f"--seed={seed}",
    ]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL if args.quick else None)
    return train / "checkpoints" / "last" / "pretrained_model", (cache_s + time.perf_counter() - t0) / 60


def evaluate_suite(suite: str, ckpt: Path, args) -> dict:
    from lerobot_policy_neon.evaluation.language_eval import language_report
    from lerobot_policy_neon.evaluation.policy_actor import PolicyActor
    from lerobot_policy_neon.evaluation.suite_baselines import measure

    seeds = list(range(EVAL_SEED, EVAL_SEED + args.eval_episodes))
    actor = PolicyActor(str(ckpt))
    image = 64 if args.quick else args.policy["image_size"]
    tasks = suite_tasks(suite)
    baselines = measure(tasks, args.eval_episodes, EVAL_SEED, ("expert", "language_blind"), progress=False)
    return {
        t: {
            **language_report(actor, t, seeds, image),
            **{k: baselines[t][k] for k in ("expert", "language_blind", "chance")},
        }
        for t in tasks
    }


def _rounded(v):
    return [round(x, 3) for x in v] if isinstance(v, list) else round(v, 3)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--suites", nargs="+", default=["g1_object", "g1_goal", "g1_long"])
    ap.add_argument("--episodes", type=int, default=100, help="recorded scenes per task")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--fusion", default="query+film", help="NeonConfig.language_fusion (model/fusion.py)")
    ap.add_argument("--out", type=Path, default=ROOT / "outputs" / "language")
    ap.add_argument(
        "--preset", type=Path, default=PRESET, help="the training preset (a lerobot-train config)"
    )
    ap.add_argument(
        "--train-seeds",
        type=int,
        nargs="+",
        default=[TRAIN_SEED],
        help="lerobot-train's seeds, one policy each (the recording keeps its own, 1000): a figure's spread",
    )
    ap.add_argument(
        "--settle-steps",
        type=int,
        help="steps recorded after each success, the expert holding still (default: the recorder's, 3): "
        "states after a success condition is met become training inputs",
    )
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    args.policy = json.loads(args.preset.read_text())["policy"]
    families = QUICK_FAMILIES if args.quick else (args.policy["backbone"],)
    if args.quick:
        args.suites, args.episodes, args.steps, args.eval_episodes = ["g1_object"], 2, 4, 1
    args.out.mkdir(parents=True, exist_ok=True)
    tasks, minutes = {}, {}
    for backbone in families:
        for suite in args.suites:
            per_seed = []
            for seed in args.train_seeds:
                done = (
                    args.out / f"report_{run_name(suite, backbone, args, seed)}.json"
                )  # a rerun with other settings trains anew
                if done.is_file():
                    report = json.loads(done.read_text())
                else:
                    ckpt, train_min = train_suite(suite, backbone, args, seed)
                    report = {"train_minutes": train_min, "tasks": evaluate_suite(suite, ckpt, args)}
                    done.write_text(json.dumps(report, indent=2))
                per_seed.append(report)
            minutes[f"{suite}/{backbone}"] = round(max(r["train_minutes"] for r in per_seed), 1)
            for task in per_seed[0]["tasks"]:
                r = pool_training_seeds([rep["tasks"][task] for rep in per_seed])
                tasks[task if len(families) == 1 else f"{task}/{backbone}"] = r
    seeds = args.train_seeds
    print(f"\n{args.eval_episodes} held-out scenes per task (seeds {EVAL_SEED}+), fusion={args.fusion}")
    if len(seeds) > 1:
        print(f"means over {len(seeds)} policies (training seeds {', '.join(map(str, seeds))})")
    cols = (
        "success",
        "heldout_phrasing",
        "swap_success",
        "follow_rate",
        "chose_named",
        "expert",
        "language_blind",
        "chance",
    )
    print("| task | " + " | ".join(cols) + " | nonsense: nothing / own / another |")
    print("|---|" + "---|" * (len(cols) + 1))
    for task, r in tasks.items():
        odd = " / ".join(f"{v:.0%}" for v in r["nonsense"].values())
        cells = (f"{r[c]:.0%}" if c in r else "-" for c in cols)  # chose_named: object-naming tasks only
        print(f"| {task} | " + " | ".join(cells) + f" | {odd} |")
    for task, r in tasks.items():  # which names the policies tell apart, over every seed's episodes
        if "engaged_first" in r:
            rows = "; ".join(
                f"{named}: " + ", ".join(f"{e} {k}" for e, k in row.items())
                for named, row in r["engaged_first"].items()
            )
            print(f"{task}: named -> first engaged (episodes): {rows}")
    for task, r in tasks.items():  # which unseen wordings are misread, and as what
        if "heldout_executed" not in r:  # a report kept from before the table existed
            continue
        rows = "; ".join(
            f"{wording!r}: " + ", ".join(f"{did} {k}" for did, k in row.items())
            for wording, row in r["heldout_executed"].items()
        )
        print(f"{task}: held-out wording -> carried out (episodes): {rows}")
    if len(seeds) > 1:
        for task, r in tasks.items():
            each = ", ".join(f"{v:.0%}" for v in r["success_per_seed"])
            low, high = r["success_ci95"]
            print(f"{task}: success per seed {each}; pooled {r['success']:.0%} [{low:.0%}, {high:.0%}]")
    print(f"cache + training minutes per suite: {minutes}")
    keep = ("success", "heldout_phrasing", "follow_rate", "chose_named", "expert", "language_blind", "chance")
    keep += ("success_per_seed", "success_ci95") if len(seeds) > 1 else ()
    print(
        json.dumps(
            {
                "tasks": {t: {k: _rounded(r[k]) for k in keep if k in r} for t, r in tasks.items()},
                "train_minutes": max(minutes.values()),
                "train_minutes_per_suite": minutes,
                "fusion": args.fusion,
                "training_seeds": seeds,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

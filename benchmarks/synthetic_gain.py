"""DreamGen-style synthetic data on the task suite, labelled from video alone.

    python benchmarks/synthetic_gain.py [--seen-task push_object] [--new-task touch_object]
                                        [--preset configs/cpu_language.json] [--steps <the preset's>]
    python benchmarks/synthetic_gain.py --quick     # tiny budget: checks the pipeline end to end

Data (`neon synth generate`): K seed expert demos of each seed task (the seen task among them) in
the default scene; M episodes of the seen task rendered in new variations (table colours, light,
camera tilt, object colours, workspace shift, distractors); M episodes of the new task, which no seed
demo shows, in the default scene (standing in for a world model's dreams of a new verb in a seen
scene: by default "touch the named object", in the object scene the `push_object` demos show). The
M-episode sets are treated as videos: their states and actions are withheld from everything below
except the oracle lines and the label-error figures.

An inverse dynamics model trained on the K seed demos only labels them from frames alone (it also
estimates the states the policy will be trained on); the physics filter replays the labels in each
episode's scene and keeps those that pass. Neon (the preset's decoder recipe, from the feature cache,
the same steps per line) is trained on each line's data and rolled out on seeds no dataset used:

- new_behaviour (the new task, default scenes): seed only (never saw the task); + the video-labelled
  synthetic of the new task (every `--train-seeds`); + the same labels without the physics filter;
  + its true actions (oracle).
- video_only (the seen task, held-out variations): seed only; + the video-labelled synthetic; + the
  same episodes labelled with their recorded states (upper line); + their true actions (oracle).

Every line stands beside the scripted expert, the blind and language-blind experts, holding still and
chance on the same seeds.
Stages are kept under --work, so a rerun resumes (--fresh starts over). Last line: one JSON object.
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
from lerobot_policy_neon.evaluation.suite_baselines import chance_level, make_actor  # noqa: E402
from lerobot_policy_neon.sim.env import NeonG1Env  # noqa: E402
from lerobot_policy_neon.sim.rollout import run_episode  # noqa: E402
from lerobot_policy_neon.synth.generate import generate  # noqa: E402
from lerobot_policy_neon.synth.idm import label_dataset, train_idm  # noqa: E402
from lerobot_policy_neon.synth.validate import NothingAccepted, validate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
VARIATIONS = yaml.safe_load((ROOT / "configs" / "synth" / "push_varied.yaml").read_text())["variations"]
PRESET = ROOT / "configs" / "cpu_language.json"
# what the feature cache fixes (or the script sets), so not taken from the preset's policy
NOT_RECIPE = ("type", "backbone", "text_encoder", "image_size", "device", "push_to_hub", "control_mode")
BASELINES = ("expert", "blind", "language_blind", "still")


def _once(out: Path, make) -> Path:
    """Run `make(tmp)` unless `out` exists; the result appears at `out` only when complete."""
    if not out.exists():
        tmp = out.with_name(f".{out.name}.partial")
        shutil.rmtree(tmp, ignore_errors=True)
        make(tmp)
        tmp.rename(out)
    return out


def _json_once(path: Path, compute) -> dict:
    if path.exists():
        return json.loads(path.read_text())
    result = compute()
    path.write_text(json.dumps(result, indent=2))
    return result


def _generated(work: Path, name: str, tasks: list[str], n: int, seed: int, args, variations) -> Path:
    spec = {
        "name": name,
        "seed": seed,
        "image_size": args.image_size,
        "tasks": [{"task": task, "episodes": n} for task in tasks],
    }
    if variations:
        spec["variations"] = variations
    spec_path = work / f"{name}.yaml"
    spec_path.write_text(yaml.safe_dump(spec))
    out = work / name
    if not out.exists():  # generate resumes its own parts
        generate(spec_path, out, workers=args.workers)
    return out


def _merge(roots: list[Path], out: Path) -> Path:
    from lerobot.datasets.aggregate import aggregate_datasets

    def make(tmp: Path) -> None:
        repo_ids = [
            json.loads((r / "meta" / "info.json").read_text()).get("repo_id", f"neon/{r.name}") for r in roots
        ]
        aggregate_datasets(repo_ids=repo_ids, aggr_repo_id=f"neon/{out.name}", roots=roots, aggr_root=tmp)

    return _once(out, make)


def _rollouts(task: str, variations, seeds, actor=None, policy=None, image_size: int = 128) -> dict:
    cameras = {"cameras": ()} if actor is not None else {}  # the scripted baselines need no pixels
    env = NeonG1Env(task=task, image_size=image_size, variations=variations, **cameras)
    with torch.no_grad():
        if actor is not None:
            wins = sum(run_episode(env, actor(env), s).success for s in seeds)
        else:
            trained = policy
            chunk = trained.policy.config.chunk_size
            wins = sum(
                rollout_episode(
                    trained.policy, trained.pre, trained.post, env, s, delay=0, horizon=chunk, rtc=False
                ).success
                for s in seeds
            )
    env.close()
    lo, hi = wilson(wins, len(seeds))
    return {
        "success": wins / len(seeds),
        "wins": wins,
        "episodes": len(seeds),
        "ci95": [round(lo, 3), round(hi, 3)],
    }


def _train_and_eval(name: str, data: Path, evals: dict, work: Path, args, backbone: str, seed: int) -> dict:
    """Train one policy on `data` and roll it out on every {label: (task, variations, seeds)}."""

    def compute():
        cache = _once(
            work / f"cache_{data.name}",
            lambda tmp: build_feature_cache(
                NeonConfig(backbone=backbone, image_size=args.image_size, device="cpu"),
                f"neon/{data.name}",
                data,
                tmp,
            ),
        )
        recipe = {k: v for k, v in args.policy.items() if k not in NOT_RECIPE}
        recipe["scheduler_decay_steps"] = args.steps
        trained = train_from_cache(cache, args.steps, args.batch, seed=seed, **recipe)
        info = json.loads((data / "meta" / "info.json").read_text())
        return {
            "train_episodes": info["total_episodes"],
            "train_frames": info["total_frames"],
            "train_s": round(trained.train_s, 1),
            "seed": seed,
            "steps": args.steps,
            "batch": args.batch,
            "recipe": {k: getattr(trained.policy.config, k) for k in recipe},  # as the policy was built
            **{
                label: _rollouts(task, var, seeds, policy=trained, image_size=args.image_size)
                for label, (task, var, seeds) in evals.items()
            },
        }

    (work / "results").mkdir(exist_ok=True)
    return _json_once(
        work / "results" / f"{name}_steps{args.steps}_{args.preset.stem}_seed{seed}.json", compute
    )


def _filter(work: Path, name: str) -> dict:
    """The physics filter's report; `<name>_ok` holds the accepted episodes (absent when none)."""
    out = work / f"{name}_ok"
    shutil.rmtree(out, ignore_errors=True)
    try:
        report = validate(work / f"{name}_labelled", out)
    except NothingAccepted as e:
        report = e.report
    return {k: report[k] for k in ("episodes", "accepted", "yield", "reasons")}


def _with_synthetic(seed_ds: Path, work: Path, name: str) -> Path:
    """The seed demos plus the accepted synthetic episodes (the seed demos alone when none passed)."""
    accepted = work / f"{name}_ok"
    return _merge([seed_ds, accepted], work / f"mix_{name}") if accepted.exists() else seed_ds


def _quick(args) -> str:
    args.seed_demos, args.generated, args.steps, args.idm_steps, args.eval_episodes = 3, 3, 5, 20, 1
    args.image_size, args.idm_image_size, args.train_seeds = 64, 64, [0]
    args.seed_tasks = ["reach_point", "push_object"]
    return "tiny:torchvision"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seen-task", default="push_object")
    ap.add_argument("--new-task", default="touch_object", help="a task no seed demo shows")
    ap.add_argument(
        "--seed-tasks",
        nargs="+",
        default=["reach_point", "push_object", "table_goal"],
        help="the tasks the seed demos show (the IDM learns from these only)",
    )
    ap.add_argument("--seed-demos", type=int, default=40, help="per seed task")
    ap.add_argument("--idm-image-size", type=int, default=224)
    ap.add_argument("--generated", type=int, default=100, help="episodes per synthetic set")
    ap.add_argument(
        "--preset",
        type=Path,
        default=PRESET,
        help="a lerobot-train config: its policy's decoder recipe and steps",
    )
    ap.add_argument("--steps", type=int, help="training steps per line (default: the preset's)")
    ap.add_argument("--batch", type=int, help="batch size (default: the preset's)")
    ap.add_argument("--idm-steps", type=int, default=2000)
    ap.add_argument("--gap", type=int, default=4)
    ap.add_argument("--eval-episodes", type=int, default=50)
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument(
        "--train-seeds", type=int, nargs="+", default=[0, 1], help="for the new-behaviour synthetic line"
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--train-all",
        action="store_true",
        help="train the unfiltered and further-seed new-behaviour lines even when the oracle's interval "
        "does not clear seed-only's (by default they are skipped then: they could not say yes or no)",
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--fresh", action="store_true", help="delete --work first")
    ap.add_argument("--work", default="outputs/synthetic_gain")
    args = ap.parse_args()
    preset = json.loads(args.preset.read_text())
    args.policy, args.steps = preset["policy"], args.steps or preset["steps"]
    args.batch = args.batch or preset["batch_size"]
    backbone = _quick(args) if args.quick else args.policy["backbone"]
    work = Path(args.work)
    if args.fresh:
        shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True, exist_ok=True)
    seen, new = args.seen_task, args.new_task

    if seen not in args.seed_tasks or new in args.seed_tasks:
        raise SystemExit(
            f"--seed-tasks {args.seed_tasks} must include --seen-task {seen} and not --new-task {new}"
        )
    seed_ds = _generated(work, "seed", args.seed_tasks, args.seed_demos, 1, args, None)
    seen_videos = _generated(work, "seen_varied", [seen], args.generated, 2, args, VARIATIONS)
    new_videos = _generated(work, "new_task", [new], args.generated, 3, args, None)
    idm = _json_once(
        work / "idm.json",
        lambda: train_idm(
            seed_ds,
            work / "idm",
            gap=args.gap,
            steps=args.idm_steps,
            pretrained=not args.quick,
            image_size=args.idm_image_size,
        ),
    )
    labels, filtered = {}, {}
    for name, videos, use_state in (
        ("seen_video", seen_videos, False),
        ("seen_states", seen_videos, True),
        ("new_video", new_videos, False),
    ):

        def label(videos=videos, use_state=use_state, name=name):
            out = work / f"{name}_labelled"
            shutil.rmtree(out, ignore_errors=True)
            return label_dataset(work / "idm", videos, out, use_state=use_state)

        labels[name] = _json_once(work / f"{name}_labels.json", label)
        filtered[name] = _json_once(work / f"{name}_filter.json", lambda name=name: _filter(work, name))

    first = 90_000
    seen_eval = (seen, VARIATIONS, list(range(first, first + args.eval_episodes)))
    new_eval = (new, None, list(range(first, first + args.eval_episodes)))
    train = lambda name, data, evals, seed=0: _train_and_eval(name, data, evals, work, args, backbone, seed)  # noqa: E731
    seed_only = train("seed_only", seed_ds, {"seen": seen_eval, "new": new_eval})
    new_oracle = train(
        "new_oracle", _merge([seed_ds, new_videos], work / "mix_new_oracle"), {"new": new_eval}
    )
    new_mix = _with_synthetic(seed_ds, work, "new_video")
    unfiltered = _merge([seed_ds, work / "new_video_labelled"], work / "mix_new_video_unfiltered")
    # true actions must beat no data at all for a synthetic line to be able to say yes or no
    can_tell = new_oracle["new"]["ci95"][0] > seed_only["new"]["ci95"][1] or args.train_all
    synthetic_runs = [  # the headline line, every training seed, before the other lines
        train("new_video", new_mix, {"new": new_eval}, seed)["new"]
        for seed in (args.train_seeds if can_tell else args.train_seeds[:1])
    ]
    new_behaviour = {
        "seed_only": seed_only["new"],
        "synthetic": synthetic_runs[0],
        "synthetic_unfiltered": train("new_video_unfiltered", unfiltered, {"new": new_eval})["new"]
        if can_tell
        else None,
        "oracle": new_oracle["new"],
    }
    video_only = {
        "seed_only": seed_only["seen"],
        "synthetic": train(
            "seen_video",
            _with_synthetic(seed_ds, work, "seen_video"),
            {"seen": seen_eval},
        )["seen"],
        "synthetic_with_states": train(
            "seen_states",
            _with_synthetic(seed_ds, work, "seen_states"),
            {"seen": seen_eval},
        )["seen"],
        "oracle": train(
            "seen_oracle", _merge([seed_ds, seen_videos], work / "mix_seen_oracle"), {"seen": seen_eval}
        )["seen"],
    }
    baselines = {
        which: _json_once(
            work / "results" / f"baselines_{which}.json",
            lambda ev=ev: {
                kind: _rollouts(ev[0], ev[1], ev[2], actor=lambda env, k=kind: make_actor(k, env))
                for kind in BASELINES
            },
        )
        for which, ev in (("seen", seen_eval), ("new", new_eval))
    }
    _report(args, idm, labels, filtered, video_only, new_behaviour, synthetic_runs, baselines)


def _pct(r: dict | None) -> str:
    if r is None:
        return "not trained: the oracle's interval does not clear seed-only's (--train-all trains it)"
    return f"{r['success']:4.0%} [{r['ci95'][0]:.0%}-{r['ci95'][1]:.0%}]"


def _report(args, idm, labels, filtered, video_only, new_behaviour, synthetic_runs, baselines) -> None:
    n = args.eval_episodes
    print(
        f"\nK={args.seed_demos} seed demos of each of {args.seed_tasks}; M={args.generated} per synthetic set"
    )
    print(
        f"IDM: {idm['pairs']} frame pairs from the seed demos, gap {args.gap}, CNN input {args.idm_image_size} px"
    )
    print(
        "| labels | action MAE per group vs withheld truth | state MAE (video-only) | filter kept | reasons |"
    )
    print("|---|---|---|---|---|")
    for name in labels:
        rep = filtered[name]
        print(
            f"| {name} | {labels[name]['action_mae_by_group']} | {labels[name]['state_mae_by_group'] or '-'} "
            f"| {rep['accepted']}/{rep['episodes']} | {rep['reasons']} |"
        )
    chance = {"seen": chance_level(args.seen_task), "new": chance_level(args.new_task)}
    for title, lines, which in (
        (f"video_only: {args.seen_task}, held-out variations", video_only, "seen"),
        (f"new_behaviour: {args.new_task} (no seed demo), default scenes", new_behaviour, "new"),
    ):
        print(f"\n{title}, {n} episodes per line (95% Wilson)")
        for name, r in {**lines, **{f"baseline: {k}": v for k, v in baselines[which].items()}}.items():
            print(f"  {name:28s} {_pct(r)}")
        if chance[which] is not None:
            print(f"  {'chance (1 / what it names)':28s} {chance[which]:4.0%}")
    wins, episodes = sum(r["wins"] for r in synthetic_runs), sum(r["episodes"] for r in synthetic_runs)
    pooled = {"success": wins / episodes, "ci95": [round(x, 3) for x in wilson(wins, episodes)]}
    if len(synthetic_runs) > 1:
        print(
            f"  new_behaviour synthetic per train seed: {[f'{r["success"]:.0%}' for r in synthetic_runs]}, "
            f"pooled {_pct(pooled)}"
        )
    oracle, syn, seed = (new_behaviour[k]["success"] for k in ("oracle", "synthetic", "seed_only"))
    print(
        json.dumps(
            {
                "video_only": {k: v["success"] for k, v in video_only.items()},
                "new_behaviour": {
                    "task": args.new_task,
                    **{k: v and v["success"] for k, v in new_behaviour.items()},
                    "synthetic_per_seed": [r["success"] for r in synthetic_runs],
                    "synthetic_pooled": pooled,
                    "synthetic_over_seed_only_points": round(100 * (syn - seed), 1),
                    "synthetic_of_oracle": round(syn / oracle, 3) if oracle else None,
                    "oracle_clears_seed_only": new_behaviour["oracle"]["ci95"][0]
                    > new_behaviour["seed_only"]["ci95"][1],
                },
                "idm_mae_rad": labels["new_video"]["action_mae_by_group"],
                "idm_mae_rad_seen_video": labels["seen_video"]["action_mae_by_group"],
                "idm_mae_rad_seen_states": labels["seen_states"]["action_mae_by_group"],
                "filter_yield": {k: round(v["yield"], 3) for k, v in filtered.items()},
                "baselines": {w: {k: v["success"] for k, v in b.items()} for w, b in baselines.items()},
                "chance": chance,
                "eval_episodes": n,
            }
        )
    )


if __name__ == "__main__":
    main()

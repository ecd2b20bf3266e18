"""Neon vs LeRobot's ACT, Diffusion Policy and SmolVLA on the G1 task suite: one multi-task policy per
method and suite, the same recorded episodes, the same held-out seeds, beside what a policy without
the information gets.

    python benchmarks/peers.py [--suites g1_object g1_spatial g1_goal g1_long] [--methods ...]
                               [--wallclock-s 600] [--headline-seeds 3] [--eval-episodes 50]
    python benchmarks/peers.py --quick     # tiny configs, one suite, a few steps: checks the pipeline

Resumable: every finished cell (suite x method x budget x training seed) is kept as JSON under
`--work`/cells and skipped when the command runs again, so the several hours it takes can run in
pieces; each cell records when it ran and the machine's load average before and after.

Per suite, `record_suite` records the scripted expert's episodes of every task (seed 1000...), and
each method trains on them with the unchanged `lerobot-train` (batch 16) and is evaluated with the
unchanged `lerobot-eval --env.type=neon_g1 --env.task=<suite>` on the same held-out seeds (5000...).
Budgets: `wallclock` (every method the same training time on this machine; its seconds per step are
measured once in a short run, and Neon's budget also pays for building its feature cache) on every
suite; `steps` (the same optimizer steps) on the headline suite only, as are the extra training
seeds. `--quick` runs the steps budget alone (2 steps), one ACT learning rate. Settings are what a careful LeRobot user would pick for a short CPU budget (see METHODS and
the "who had what" table it prints); ACT's learning rate is chosen by a sweep on the headline suite
(`--act-lrs`), reported with the rest. The suite's information-ablated baselines (scripted expert,
blind expert, language-blind expert, holding still, chance) come from
`evaluation/suite_baselines.py` on the same seeds. Success per method is pooled over tasks, seeds
and episodes with a 95% Wilson interval, plus the per-seed mean and spread. Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from lerobot_policy_neon.evaluation.intervals import wilson  # noqa: E402
from lerobot_policy_neon.sim.suites import suite_tasks  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "configs" / "cpu_demo.json"
BIN = Path(sys.executable).parent
BATCH = 16
TRAIN_SEED, EVAL_SEED = 1000, 5000
HEADLINE = "g1_object"


@dataclass
class Method:
    name: str
    weights: str  # which pretrained weights it starts from, for the table
    settings: str  # what it was given, in words, for the "who had what" table
    args: list[str]  # lerobot-train arguments
    uses_cache: bool = False
    calibration_steps: int = 20
    quick_args: list[str] = field(default_factory=list)  # replace the same keys in `args` with --quick
    warmup: str | None = None  # the flag of a warmup the budget scales: min(warmup_max, steps // 10)
    warmup_max: int = 100
    decay: str | None = None  # the flag of an LR decay length set to the step budget

    def train_args(self, steps: int, quick: bool) -> list[str]:
        merged = {a.split("=", 1)[0]: a for a in self.args}
        merged |= {a.split("=", 1)[0]: a for a in (self.quick_args if quick else [])}
        out = list(merged.values())
        if self.warmup:
            out.append(f"{self.warmup}={min(self.warmup_max, steps // 10)}")
        if self.decay:
            out.append(f"{self.decay}={steps}")
        return out


def act(lr: float) -> Method:
    """ACT with AdamW at `lr` on every parameter group (LeRobot's default: 1e-5, no schedule) and a
    linear warmup + cosine decay over the budget, as one would set it for a short run."""
    return Method(
        f"act_lr{lr:g}",
        "none (ResNet-18 from scratch: ImageNet weights are not available offline here)",
        f"lr {lr:g} (AdamW, wd 1e-4) with warmup min(100, steps/10) + cosine; chunk 16, all 16 executed",
        [
            "--policy.type=act",
            "--policy.pretrained_backbone_weights=null",
            "--policy.chunk_size=16",
            "--policy.n_action_steps=16",
            f"--policy.optimizer_lr={lr:g}",
            f"--policy.optimizer_lr_backbone={lr:g}",
            "--use_policy_training_preset=false",
            "--optimizer.type=adamw",
            f"--optimizer.lr={lr:g}",
            "--optimizer.weight_decay=1e-4",
            "--scheduler.type=cosine_annealing_with_warmup",
        ],
        calibration_steps=10,
        quick_args=["--policy.dim_model=32", "--policy.dim_feedforward=64", "--policy.n_heads=2"],
        warmup="--scheduler.num_warmup_steps",
    )


def methods(tiny_smolvlm: Path, act_lrs: list[float]) -> dict[str, Method]:
    neon = [f"--config_path={PRESET}"]
    neon_quick = ["--policy.backbone=tiny:torchvision", "--policy.image_size=64"]
    neon_settings = (
        "the CPU preset (configs/cpu_demo.json): lr 3e-4, warmup min(100, steps/10), decay over the budget"
    )
    table = {
        "neon_golf": Method(
            "neon_golf",
            "MobileNetV2 ImageNet + MiniLM (frozen)",
            neon_settings + ", golf head",
            [*neon, "--policy.head_type=golf"],
            uses_cache=True,
            calibration_steps=60,
            quick_args=neon_quick,
            warmup="--policy.scheduler_warmup_steps",
            decay="--policy.scheduler_decay_steps",
        ),
        "neon_flow": Method(
            "neon_flow",
            "MobileNetV2 ImageNet + MiniLM (frozen)",
            neon_settings + ", flow head (4 Euler steps)",
            [*neon, "--policy.head_type=flow"],
            uses_cache=True,
            calibration_steps=40,
            quick_args=neon_quick,
            warmup="--policy.scheduler_warmup_steps",
            decay="--policy.scheduler_decay_steps",
        ),
        "diffusion": Method(
            "diffusion",
            "none (ResNet-18 from scratch, GroupNorm: ImageNet weights are not available offline here)",
            "the Diffusion Policy paper's horizon 16 / 8 executed / 2 observation frames (LeRobot 0.6.1's "
            "default is 64 / 32), drop_n_last_frames 7 to match; U-Net (256, 512, 1024); DDIM 10 steps; "
            "LeRobot's lr 1e-4 + cosine, warmup min(500, steps/10)",
            [
                "--policy.type=diffusion",
                "--policy.pretrained_backbone_weights=null",
                "--policy.use_group_norm=true",
                "--policy.crop_shape=[112,112]",
                "--policy.horizon=16",
                "--policy.n_action_steps=8",
                "--policy.n_obs_steps=2",
                "--policy.drop_n_last_frames=7",
                "--policy.down_dims=[256,512,1024]",
                "--policy.noise_scheduler_type=DDIM",
                "--policy.num_inference_steps=10",
            ],
            calibration_steps=6,
            quick_args=[
                "--policy.down_dims=[32,64]",
                "--policy.num_inference_steps=2",
                "--policy.crop_shape=[56,56]",
            ],
            warmup="--policy.scheduler_warmup_steps",
            warmup_max=500,
        ),
        "smolvla": Method(
            "smolvla",
            "none: a tiny random-initialised SmolVLM twin stands in (SmolVLM2 weights are not available "
            "offline here), so this row is SmolVLA's action expert without a pretrained VLM",
            "64 px, the most the stand-in's vision uses; chunk 16, all 16 executed; LeRobot's preset",
            [
                "--policy.type=smolvla",
                f"--policy.vlm_model_name={tiny_smolvlm}",
                "--policy.load_vlm_weights=false",
                "--policy.resize_imgs_with_padding=[64,64]",
                "--policy.chunk_size=16",
                "--policy.n_action_steps=16",
            ],
            calibration_steps=20,
        ),
    }
    for lr in act_lrs:
        table[act(lr).name] = act(lr)
    return table


def _run(name: str, args: list[str], log: Path) -> str:
    """Run a LeRobot CLI, keep its output in `log`, raise with the tail when it fails."""
    cmd = [str(BIN / name), *args]
    log.parent.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    log.write_text(" ".join(cmd) + "\n" + proc.stdout + proc.stderr)
    if proc.returncode != 0:
        raise RuntimeError(f"{name} failed (log: {log}):\n{(proc.stdout + proc.stderr)[-3000:]}")
    return proc.stdout + proc.stderr


def _train(
    method: Method, suite: str, data: Path, cache: Path, steps: int, seed: int, out: Path, quick: bool
) -> float:
    """lerobot-train for `steps` steps into `out`; returns the seconds the training loop took."""
    shutil.rmtree(out, ignore_errors=True)
    root = cache / "dataset" if method.uses_cache else data
    args = [
        *method.train_args(steps, quick),
        f"--dataset.repo_id=neon/{suite}",
        f"--dataset.root={root}",
        "--dataset.video_backend=pyav",
        f"--steps={steps}",
        f"--batch_size={BATCH}",
        f"--save_freq={steps}",
        f"--log_freq={max(1, steps // 2)}",
        f"--seed={seed}",
        "--num_workers=2",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--wandb.enable=false",
        f"--output_dir={out}",
    ]
    if method.uses_cache:
        args.append(f"--policy.feature_cache={cache}")
    t0 = time.perf_counter()
    text = _run("lerobot-train", args, out.with_suffix(".train.log"))
    total = time.perf_counter() - t0
    loop = re.findall(rf"\| {steps}/{steps} \[(?:(\d+):)?(\d+):(\d+)<", text)  # tqdm's own total
    if not loop:
        return total
    h, m, sec = loop[-1]
    return 3600 * int(h or 0) + 60 * int(m) + int(sec)


def _seconds_per_step(log_text: str) -> float:
    """Mean update + data-wait seconds of the last logged window (lerobot-train resets them per log)."""
    found = re.findall(r"updt_s:([\d.]+) data_s:([\d.]+)", log_text)
    if not found:
        raise RuntimeError("lerobot-train printed no updt_s/data_s line to calibrate from")
    updt, data = found[-1]
    return float(updt) + float(data)


def _evaluate(ckpt: Path, suite: str, n: int, image: int, out: Path) -> dict[str, list[bool]]:
    """lerobot-eval on every task of the suite: {task: successes}, in the suite's task order."""
    shutil.rmtree(out, ignore_errors=True)
    _run(
        "lerobot-eval",
        [
            f"--policy.path={ckpt}",
            "--env.type=neon_g1",
            f"--env.task={suite}",
            f"--env.image_size={image}",
            f"--eval.n_episodes={n}",
            f"--eval.batch_size={min(10, n)}",
            "--eval.use_async_envs=false",
            "--policy.device=cpu",
            f"--seed={EVAL_SEED}",
            f"--output_dir={out}",
        ],
        out.with_suffix(".eval.log"),
    )
    info = json.loads((out / "eval_info.json").read_text())
    tasks = suite_tasks(suite)
    return {tasks[g["task_id"]]: [bool(s) for s in g["metrics"]["successes"]] for g in info["per_task"]}


def _policy_figures(ckpt: Path, task: str, image: int, calls: int = 32, repeats: int = 3) -> dict:
    """Trainable parameters and select_action latency per action (preprocessing included, amortised
    over whole chunks), median of `repeats` runs on one sim observation."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from lerobot_policy_neon.sim.env import NeonG1Env
    from lerobot_policy_neon.sim.env_processor import policy_batch

    cfg = PreTrainedConfig.from_pretrained(ckpt)
    cfg.device = "cpu"
    policy = get_policy_class(cfg.type).from_pretrained(ckpt, config=cfg).eval()
    pre, _ = make_pre_post_processors(cfg, pretrained_path=str(ckpt))
    env = NeonG1Env(task=task, image_size=image)
    obs, _ = env.reset(seed=EVAL_SEED)
    batch = policy_batch(obs, env.task_description)
    env.close()
    runs = []
    with torch.inference_mode():
        for _ in range(repeats):
            policy.reset()
            t0 = time.perf_counter()
            for _ in range(calls):
                policy.select_action(pre(dict(batch)))
            runs.append(1000 * (time.perf_counter() - t0) / calls)
    return {
        "trainable_params": sum(p.numel() for p in policy.parameters() if p.requires_grad),
        "ms_per_action": round(statistics.median(runs), 2),
    }


class Suite:
    """A suite's recorded episodes, Neon's feature cache and its baselines, each made once under `work`."""

    def __init__(self, name: str, args, work: Path):
        self.name, self.args, self.dir = name, args, work / name
        self.data, self.cache = self.dir / "data", self.dir / "cache"
        self.tasks = suite_tasks(name)

    def prepare(self) -> float:
        """Record and cache what is missing; returns the seconds the cache took to build (kept)."""
        from lerobot_policy_neon.configuration_neon import NeonConfig
        from lerobot_policy_neon.data.feature_cache import build_feature_cache
        from lerobot_policy_neon.sim.record import record_suite

        done = self.dir / "cache_seconds.json"
        if done.is_file():
            return json.loads(done.read_text())["seconds"]
        a = self.args
        record_suite(
            self.name,
            a.episodes,
            self.data,
            image_size=a.image_size,
            seed=TRAIN_SEED,
            repo_id=f"neon/{self.name}",
        )
        preset = json.loads(PRESET.read_text())["policy"]
        overrides = {"backbone": "tiny:torchvision", "image_size": 64} if a.quick else {}
        cfg = NeonConfig(**{**{k: v for k, v in preset.items() if k != "type"}, **overrides})
        shutil.rmtree(self.cache, ignore_errors=True)
        t0 = time.perf_counter()
        build_feature_cache(cfg, f"neon/{self.name}", self.data, self.cache, progress=False)
        seconds = time.perf_counter() - t0
        done.write_text(json.dumps({"seconds": seconds}))
        return seconds

    def baselines(self) -> dict:
        from lerobot_policy_neon.evaluation.suite_baselines import KINDS, measure

        path = self.dir / "baselines.json"
        if not path.is_file():
            rows = measure(self.tasks, self.args.eval_episodes, EVAL_SEED, KINDS, progress=False)
            path.write_text(json.dumps(rows))
        return json.loads(path.read_text())


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def run_cell(path: Path, method: Method, suite: Suite, steps: int, seed: int, cache_s: float) -> dict:
    """Train, evaluate and time one cell, or read it back when an earlier run finished it."""
    if path.is_file():
        print(f"kept {path.relative_to(path.parents[3])}", flush=True)
        return json.loads(path.read_text())
    a = suite.args
    started, load_before = datetime.now(UTC).isoformat(timespec="seconds"), _load()
    out = path.with_suffix("")
    train_s = _train(method, suite.name, suite.data, suite.cache, steps, seed, out, a.quick)
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    per_task = _evaluate(ckpt, suite.name, a.eval_episodes, a.image_size, out / "eval")
    cell = {
        "method": method.name,
        "suite": suite.name,
        "seed": seed,
        "steps": steps,
        "train_s": round(train_s + (cache_s if method.uses_cache else 0.0), 1),
        "s_per_step": round(_seconds_per_step(out.with_suffix(".train.log").read_text()), 4),
        "successes": per_task,
        **_policy_figures(ckpt, suite.tasks[0], a.image_size),
        "started": started,
        "finished": datetime.now(UTC).isoformat(timespec="seconds"),
        "load_avg_before": load_before,
        "load_avg_after": _load(),
    }
    shutil.rmtree(out, ignore_errors=True)  # checkpoints and videos: the cell keeps what the table needs
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(cell, indent=1))
    print(
        "cell", json.dumps({k: cell[k] for k in ("suite", "method", "seed", "steps", "train_s")}), flush=True
    )
    return cell


def summarise(cells: list[dict]) -> dict:
    """Success pooled over tasks, seeds and episodes (Wilson 95%), per task, and across seeds."""
    wins = [w for c in cells for s in c["successes"].values() for w in s]
    per_seed = [
        sum(w for s in c["successes"].values() for w in s) / sum(len(s) for s in c["successes"].values())
        for c in cells
    ]
    tasks = cells[0]["successes"].keys()
    return {
        "success": round(sum(wins) / len(wins), 3),
        "ci95": [round(x, 3) for x in wilson(sum(wins), len(wins))],
        "per_task": {
            t: round(statistics.mean(sum(c["successes"][t]) / len(c["successes"][t]) for c in cells), 3)
            for t in tasks
        },
        "seeds": len(cells),
        "seed_mean": round(statistics.mean(per_seed), 3),
        "seed_spread": round(max(per_seed) - min(per_seed), 3),
        "episodes": len(wins),
        "steps": cells[0]["steps"],
        "train_s": round(statistics.mean(c["train_s"] for c in cells), 1),
        "trainable_params": cells[0]["trainable_params"],
        "ms_per_action": cells[0]["ms_per_action"],
    }


def run(args) -> dict:
    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    table = methods(_tiny_smolvlm(work), args.act_lrs)
    others = [m for m in args.methods if m != "act"]
    swept = [act(lr).name for lr in args.act_lrs] if "act" in args.methods else []
    suites = {s: Suite(s, args, work) for s in args.suites}
    headline = args.suites[0]
    cache_s: dict[str, float] = {}  # each suite is recorded and cached when first needed

    def prepared(suite: str) -> float:
        if suite not in cache_s:
            cache_s[suite] = suites[suite].prepare()
        return cache_s[suite]

    prepared(headline)
    pace_path = work / "pace.json"  # seconds per step, measured once per method on the first suite
    pace = json.loads(pace_path.read_text()) if pace_path.is_file() else {}
    for name in others + swept if "wallclock" in args.budgets else []:
        if name not in pace:
            m, first = table[name], suites[headline]
            out = work / "calibration" / name
            _train(m, headline, first.data, first.cache, m.calibration_steps, TRAIN_SEED, out, args.quick)
            pace[name] = _seconds_per_step(out.with_suffix(".train.log").read_text())
            shutil.rmtree(out.parent, ignore_errors=True)
            pace_path.write_text(json.dumps(pace, indent=1))
            print(f"calibration {name}: {pace[name]:.3f} s/step", flush=True)

    def steps_for(name: str, suite: str, budget: str) -> int:
        if budget == "steps":
            return args.steps
        spend = args.wallclock_s - (prepared(suite) if table[name].uses_cache else 0.0)
        return max(1, int(spend / pace[name]))

    def cell(name: str, suite: str, budget: str, seed: int) -> dict:
        steps = steps_for(name, suite, budget)
        path = work / "cells" / suite / name / f"{budget}_s{steps}_seed{seed}.json"
        return run_cell(path, table[name], suites[suite], steps, seed, prepared(suite))

    # Seed-major order, so a partial run has comparable cells: first every method and every value of
    # ACT's learning-rate sweep on the headline suite (first budget, first seed); the best ACT goes on
    # as "act"; then the other seeds, the other budget, the other suites.
    first = {n: cell(n, headline, args.budgets[0], TRAIN_SEED) for n in others + swept}
    sweep = {n: summarise([first[n]]) for n in swept}
    best_act = max(sweep, key=lambda n: sweep[n]["success"]) if sweep else None
    final = others + ([best_act] if best_act else [])
    results: dict = {b: {} for b in args.budgets}
    for s in args.suites:
        seeds = [TRAIN_SEED + i for i in range(args.headline_seeds if s == headline else 1)]
        for budget in args.budgets if s == headline else args.budgets[:1]:
            by_seed = [{n: cell(n, s, budget, seed) for n in final} for seed in seeds]
            for name in final:
                row = summarise([cells[name] for cells in by_seed])
                results[budget].setdefault(s, {})["act" if name == best_act else name] = row
    baselines = {s: suites[s].baselines() for s in args.suites}
    who = {
        ("act" if n == best_act else n): {"weights": table[n].weights, "settings": table[n].settings}
        for n in final
    }
    return {
        "results": results,
        "act_lr_sweep": sweep,
        "act_lr": best_act,
        "baselines": baselines,
        "who_had_what": who,
        "seconds_per_step": pace,
        "cache_build_s": cache_s,
    }


def _tiny_smolvlm(work: Path) -> Path:
    """SmolVLA builds its VLM from `vlm_model_name`'s config and processor: save the tiny twin's."""
    from lerobot_policy_neon.model.backbones.smolvlm import SmolVLMBackbone

    out = work / "tiny_smolvlm"
    if not (out / "config.json").is_file():
        processor = SmolVLMBackbone.tiny_processor()
        processor.save_pretrained(out)
        SmolVLMBackbone.tiny_config(processor).save_pretrained(out)
    return out


def _pc(x: float) -> str:
    return f"{100 * x:.0f}%"


def print_tables(report: dict) -> None:
    for budget, suites in report["results"].items():
        for suite, rows in suites.items():
            base = report["baselines"][suite]
            tasks = list(next(iter(rows.values()))["per_task"])
            print(f"\n== {suite}, {budget} budget ==")
            print(
                f"{'':<26}"
                + "".join(f"{t:>16}" for t in tasks)
                + f"{'pooled [95% CI]':>20}{'seeds':>7}{'spread':>8}{'steps':>7}{'train s':>9}"
            )
            for name, r in rows.items():
                cells = "".join(f"{_pc(r['per_task'][t]):>16}" for t in tasks)
                ci = f"{_pc(r['success'])} [{_pc(r['ci95'][0])}-{_pc(r['ci95'][1])}]"
                print(
                    f"{name:<26}{cells}{ci:>20}{r['seeds']:>7}{_pc(r['seed_spread']):>8}{r['steps']:>7}{r['train_s']:>9.0f}"
                )
            for kind in ("expert", "blind", "language_blind", "still", "chance"):
                vals = [base[t].get(kind) for t in tasks]
                print(
                    f"{'baseline: ' + kind:<26}"
                    + "".join(f"{('-' if v is None else _pc(v)):>16}" for v in vals)
                )
    if report["act_lr_sweep"]:
        print(
            "\nACT learning-rate sweep (headline suite, wall-clock, one seed): "
            + ", ".join(f"{n} {_pc(r['success'])}" for n, r in report["act_lr_sweep"].items())
            + f"; kept {report['act_lr']}"
        )
    print("\nwho had what:")
    for name, w in report["who_had_what"].items():
        print(f"  {name}: weights {w['weights']}; {w['settings']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--suites",
        nargs="+",
        default=[HEADLINE, "g1_spatial", "g1_goal", "g1_long"],
        help="the first is the headline suite",
    )
    ap.add_argument("--methods", nargs="+", default=["neon_golf", "neon_flow", "act", "diffusion", "smolvla"])
    ap.add_argument(
        "--act-lrs", nargs="+", type=float, default=[1e-5, 1e-4, 3e-4], help="ACT's learning-rate sweep"
    )
    ap.add_argument(
        "--budgets",
        nargs="+",
        default=["wallclock", "steps"],
        choices=["wallclock", "steps"],
        help="the first for every suite, the others on the headline suite too",
    )
    ap.add_argument("--wallclock-s", type=float, default=600.0, help="training seconds per method and suite")
    ap.add_argument("--steps", type=int, default=1200, help="optimizer steps per method (headline suite)")
    ap.add_argument("--headline-seeds", type=int, default=3, help="training seeds on the headline suite")
    ap.add_argument("--episodes", type=int, default=100, help="expert episodes recorded per task")
    ap.add_argument("--eval-episodes", type=int, default=50, help="held-out sim seeds per task")
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--work", type=Path, default=Path("outputs/peers"))
    ap.add_argument("--quick", action="store_true", help="tiny configs, one suite, a few steps and episodes")
    args = ap.parse_args()
    if args.quick:
        args.suites, args.episodes, args.eval_episodes, args.image_size = args.suites[:1], 2, 2, 64
        args.budgets, args.steps, args.headline_seeds, args.act_lrs = ["steps"], 2, 1, args.act_lrs[:1]
    torch.set_num_threads(2)
    report = run(args)
    print_tables(report)
    first = args.budgets[0]
    print(json.dumps({"suites": report["results"][first], "budget": first, **report}))


if __name__ == "__main__":
    main()

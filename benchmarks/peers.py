"""Neon vs LeRobot's ACT, Diffusion Policy and SmolVLA on the G1 sim tasks, same data, same seeds.

    python benchmarks/peers.py [--tasks reach push push_color lift_box] [--budgets wallclock steps]
                               [--wallclock-s 180] [--steps 300] [--eval-episodes 50]
    python benchmarks/peers.py --quick     # tiny configs, one task, a few steps: checks the pipeline

Per task, one set of scripted-expert episodes (seeds 1000...) is recorded and every method trains on it
with the unchanged `lerobot-train` (batch 16, seed 1000) and is evaluated with the unchanged
`lerobot-eval --env.type=neon_g1` on the same held-out seeds (5000...). Two budgets:
  steps     - every method runs the same number of optimizer steps,
  wallclock - every method gets the same training time on this machine. Each method's seconds per
              step are measured once (a short lerobot-train run, the mean of its second half of steps)
              and its step count is the budget divided by that; Neon's budget also pays for building
              its feature cache.
Methods: Neon (CPU preset: frozen MobileNetV2 + MiniLM, golf and flow heads, trained from the feature
cache), ACT and Diffusion Policy (LeRobot defaults, ResNet-18 trained from scratch: no ImageNet
weights offline), SmolVLA (a tiny random-initialised SmolVLM twin: SmolVLM2 weights are not
available offline). Prints success per task with a 95% Wilson interval, training wall-clock,
trainable parameters and policy latency per action; the last line is one JSON object.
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
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from lerobot_policy_neon.evaluation.intervals import wilson  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "configs" / "cpu_demo.json"
BIN = Path(sys.executable).parent
BATCH = 16
TRAIN_SEED, EVAL_SEED = 1000, 5000


@dataclass
class Method:
    name: str
    weights: str  # which pretrained weights it starts from, for the table
    args: list[str]  # lerobot-train --policy.* arguments
    uses_cache: bool = False
    calibration_steps: int = 20
    quick_args: list[str] = field(default_factory=list)  # replace the same keys in `args` with --quick
    warmup_steps: int | None = None  # a warmup the step budget scales down: min(this, steps // 10)
    decays_with_steps: bool = False  # its LR decay length is set to the step budget

    def train_args(self, steps: int, quick: bool) -> list[str]:
        merged = {a.split("=", 1)[0]: a for a in self.args}
        merged |= {a.split("=", 1)[0]: a for a in (self.quick_args if quick else [])}
        out = list(merged.values())
        if self.warmup_steps is not None:
            out.append(f"--policy.scheduler_warmup_steps={min(self.warmup_steps, steps // 10)}")
        if self.decays_with_steps:
            out.append(f"--policy.scheduler_decay_steps={steps}")
        return out


def methods(tiny_smolvlm: Path) -> dict[str, Method]:
    neon = [f"--config_path={PRESET}"]
    return {
        "neon_golf": Method(
            "neon_golf",
            "MobileNetV2 ImageNet + MiniLM (frozen)",
            [*neon, "--policy.head_type=golf"],
            uses_cache=True,
            calibration_steps=60,
            warmup_steps=100,
            decays_with_steps=True,
            quick_args=["--policy.backbone=tiny:torchvision", "--policy.image_size=64"],
        ),
        "neon_flow": Method(
            "neon_flow",
            "MobileNetV2 ImageNet + MiniLM (frozen)",
            [*neon, "--policy.head_type=flow"],
            uses_cache=True,
            calibration_steps=40,
            warmup_steps=100,
            decays_with_steps=True,
            quick_args=["--policy.backbone=tiny:torchvision", "--policy.image_size=64"],
        ),
        "act": Method(
            "act",
            "none (ResNet-18 from scratch)",
            [
                "--policy.type=act",
                "--policy.pretrained_backbone_weights=null",
                "--policy.chunk_size=16",
                "--policy.n_action_steps=16",
            ],
            calibration_steps=10,
            quick_args=["--policy.dim_model=32", "--policy.dim_feedforward=64", "--policy.n_heads=2"],
        ),
        "diffusion": Method(
            "diffusion",
            "none (ResNet-18 from scratch, GroupNorm)",
            [
                "--policy.type=diffusion",
                "--policy.pretrained_backbone_weights=null",
                "--policy.use_group_norm=true",
                "--policy.crop_shape=[112,112]",
                "--policy.noise_scheduler_type=DDIM",
                "--policy.num_inference_steps=10",
                "--policy.drop_n_last_frames=0",  # its default 7 drops every frame of a 5-frame reach episode
            ],
            calibration_steps=6,
            quick_args=[
                "--policy.down_dims=[32,64]",
                "--policy.num_inference_steps=2",
                "--policy.crop_shape=[56,56]",
            ],
            warmup_steps=500,
        ),
        "smolvla": Method(
            "smolvla",
            "none (tiny random SmolVLM twin)",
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


def _run(name: str, args: list[str], log: Path) -> str:
    """Run a LeRobot CLI, keep its output in `log`, raise with the tail when it fails."""
    cmd = [str(BIN / name), *args]
    log.parent.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    log.write_text(" ".join(cmd) + "\n" + proc.stdout + proc.stderr)
    if proc.returncode != 0:
        raise RuntimeError(f"{name} failed (log: {log}):\n{(proc.stdout + proc.stderr)[-3000:]}")
    return proc.stdout + proc.stderr


def _train(method: Method, task: str, data: Path, cache: Path, steps: int, out: Path, quick: bool) -> float:
    """lerobot-train for `steps` steps into `out`; returns the seconds the training loop took."""
    shutil.rmtree(out, ignore_errors=True)
    root = cache / "dataset" if method.uses_cache else data
    args = [
        *method.train_args(steps, quick),
        f"--dataset.repo_id=neon/sim_{task}",
        f"--dataset.root={root}",
        "--dataset.video_backend=pyav",
        f"--steps={steps}",
        f"--batch_size={BATCH}",
        f"--save_freq={steps}",
        f"--log_freq={max(1, steps // 2)}",
        f"--seed={TRAIN_SEED}",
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
    # the training loop's own time: lerobot-train's tqdm total, else the process time
    loop = re.findall(rf"\| {steps}/{steps} \[(?:(\d+):)?(\d+):(\d+)<", text)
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


def _evaluate(ckpt: Path, task: str, n: int, image: int, out: Path) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    _run(
        "lerobot-eval",
        [
            f"--policy.path={ckpt}",
            "--env.type=neon_g1",
            f"--env.task={task}",
            f"--env.image_size={image}",
            f"--eval.n_episodes={n}",
            f"--eval.batch_size={min(10, n)}",
            "--policy.device=cpu",
            f"--seed={EVAL_SEED}",
            f"--output_dir={out}",
        ],
        out.with_suffix(".eval.log"),
    )
    info = json.loads((out / "eval_info.json").read_text())
    successes = [bool(s) for group in info["per_task"] for s in group["metrics"]["successes"]]
    lo, hi = wilson(sum(successes), len(successes))
    return {
        "pc_success": round(100 * sum(successes) / len(successes), 1),
        "ci95": [round(100 * lo, 1), round(100 * hi, 1)],
        "episodes": len(successes),
    }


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


def _prepare(task: str, args, work: Path) -> tuple[Path, Path, float]:
    """Record the task's episodes and build Neon's feature cache; returns (data, cache, cache seconds)."""
    from lerobot_policy_neon.configuration_neon import NeonConfig
    from lerobot_policy_neon.data.feature_cache import build_feature_cache
    from lerobot_policy_neon.sim.record import record_expert

    data, cache = work / task / "data", work / task / "cache"
    shutil.rmtree(work / task, ignore_errors=True)
    counts = record_expert(
        data, task, args.episodes, image_size=args.image_size, seed=TRAIN_SEED, repo_id=f"neon/sim_{task}"
    )
    print(task, counts, flush=True)
    preset = json.loads(PRESET.read_text())["policy"]
    overrides = {"backbone": "tiny:torchvision", "image_size": 64} if args.quick else {}
    cfg = NeonConfig(**{**{k: v for k, v in preset.items() if k != "type"}, **overrides})
    t0 = time.perf_counter()
    build_feature_cache(cfg, f"neon/sim_{task}", data, cache, progress=False)
    return data, cache, time.perf_counter() - t0


def _tiny_smolvlm(work: Path) -> Path:
    """SmolVLA builds its VLM from `vlm_model_name`'s config and processor: save the tiny twin's."""
    from lerobot_policy_neon.model.backbones.smolvlm import SmolVLMBackbone

    out = work / "tiny_smolvlm"
    processor = SmolVLMBackbone.tiny_processor()
    processor.save_pretrained(out)
    SmolVLMBackbone.tiny_config(processor).save_pretrained(out)
    return out


def run(args) -> dict:
    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    table = methods(_tiny_smolvlm(work))
    chosen = [table[m] for m in args.methods]
    prepared = {args.tasks[0]: _prepare(args.tasks[0], args, work)}
    pace = json.loads(args.pace.read_text()) if args.pace else {}
    if (
        "wallclock" in args.budgets and not pace
    ):  # seconds per step, measured once per method on the first task
        data, cache, _ = prepared[args.tasks[0]]
        for m in chosen:
            out = work / "calibration" / m.name
            _train(m, args.tasks[0], data, cache, m.calibration_steps, out, args.quick)
            pace[m.name] = _seconds_per_step(out.with_suffix(".train.log").read_text())
            shutil.rmtree(out, ignore_errors=True)
            print(f"calibration {m.name}: {pace[m.name]:.3f} s/step", flush=True)

    results: dict = {}
    for task in args.tasks:
        if task not in prepared:
            prepared[task] = _prepare(task, args, work)
        data, cache, cache_s = prepared[task]
        for m in chosen:
            plan = {}
            if "steps" in args.budgets:
                plan["steps"] = args.steps
            if "wallclock" in args.budgets:
                budget = args.wallclock_s - (cache_s if m.uses_cache else 0.0)
                plan["wallclock"] = max(1, int(budget / pace[m.name]))
            done: dict[int, dict] = {}  # the same step count under both budgets is one run
            for budget, steps in plan.items():
                if steps not in done:
                    out = work / task / m.name / f"s{steps}"
                    train_s = _train(m, task, data, cache, steps, out, args.quick)
                    ckpt = out / "checkpoints" / "last" / "pretrained_model"
                    row = {
                        "steps": steps,
                        "train_s": round(train_s + (cache_s if m.uses_cache else 0), 1),
                        "s_per_step": round(_seconds_per_step(out.with_suffix(".train.log").read_text()), 4),
                    }
                    row |= _evaluate(ckpt, task, args.eval_episodes, args.image_size, out / "eval")
                    row |= _policy_figures(ckpt, task, args.image_size)
                    shutil.rmtree(out / "checkpoints" / "last" / "training_state", ignore_errors=True)
                    done[steps] = row
                results.setdefault(budget, {}).setdefault(m.name, {})[task] = done[steps]
                print(budget, task, m.name, json.dumps(done[steps]), flush=True)
    return {
        "results": results,
        "seconds_per_step": pace,
        "cache_build_s": {t: p[2] for t, p in prepared.items()},
    }


def _cell(r: dict) -> str:
    return f"{r['pc_success']:.0f}% [{r['ci95'][0]:.0f}-{r['ci95'][1]:.0f}]"


def print_tables(report: dict, methods_: dict[str, Method], tasks: list[str]) -> None:
    for budget, rows in report["results"].items():
        print(f"\n== {budget} budget ==")
        print(
            f"{'method':<11}"
            + "".join(f"{t:>20}" for t in tasks)
            + f"{'train s':>9}{'params':>11}{'ms/act':>8}"
        )
        for name, per_task in rows.items():
            cells = "".join(f"{_cell(per_task[t]):>20}" for t in tasks)
            first = per_task[tasks[0]]
            train_s = statistics.mean(per_task[t]["train_s"] for t in tasks)
            print(
                f"{name:<11}{cells}{train_s:>9.0f}{first['trainable_params']:>11,}{first['ms_per_action']:>8.1f}"
            )
        print("weights: " + "; ".join(f"{n} {methods_[n].weights}" for n in rows))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="+", default=["reach", "push", "push_color", "lift_box"])
    ap.add_argument("--methods", nargs="+", default=["neon_golf", "neon_flow", "act", "diffusion", "smolvla"])
    ap.add_argument("--budgets", nargs="+", default=["wallclock", "steps"], choices=["wallclock", "steps"])
    ap.add_argument("--wallclock-s", type=float, default=180.0, help="training seconds per method and task")
    ap.add_argument("--steps", type=int, default=300, help="optimizer steps per method and task")
    ap.add_argument("--episodes", type=int, default=100, help="expert episodes recorded per task")
    ap.add_argument("--eval-episodes", type=int, default=50, help="held-out sim seeds per method and task")
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--work", type=Path, default=Path("outputs/peers"))
    ap.add_argument(
        "--pace", type=Path, default=None, help="JSON {method: seconds per step} from an earlier calibration"
    )
    ap.add_argument("--quick", action="store_true", help="tiny configs, one task, a few steps and episodes")
    args = ap.parse_args()
    if args.quick:
        args.tasks, args.episodes, args.eval_episodes, args.image_size = args.tasks[:1], 4, 2, 64
        args.budgets, args.steps = ["steps"], 2
    torch.set_num_threads(2)
    report = run(args)
    table = methods(args.work.resolve() / "tiny_smolvlm")
    print_tables(report, table, args.tasks)
    headline = {}
    for budget, rows in report["results"].items():
        for name, per_task in rows.items():
            for task, r in per_task.items():
                headline[f"{budget}_{name}_{task}_pc_success"] = r["pc_success"]
            headline[f"{name}_ms_per_action"] = next(iter(per_task.values()))["ms_per_action"]
    print(json.dumps({**report, **headline}))


if __name__ == "__main__":
    main()

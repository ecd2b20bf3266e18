"""`make demo`: the main job on its embedded default, end to end on a CPU.

One multi-task policy for a spatial task (`reach_point`: the marker anywhere, hold it) and a
language task (`touch_object`: touch the named one of four shuffled objects):
1. record scripted-expert episodes of both tasks in the MuJoCo sim (one LeRobot v3 dataset; each
   touch_object scene once per object, so the words are all that tells its episodes apart),
2. cache the frozen CPU backbone's features (MobileNetV2 + MiniLM word tokens),
3. train Neon's decoder from the cache with the unchanged `lerobot-train`,
4. evaluate with `lerobot-eval --env.task=reach_point,touch_object` on held-out seeds, and measure
   on the same seeds what the scripted expert, a blind expert, a language-blind expert and chance get,
5. one scene, two instructions: the trained policy on the same scene told to touch two different
   objects, each run saved as a video, with what it touched.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = "neon/demo_suite"
TASKS = ("reach_point", "touch_object")
EVAL_SEED = 5000
STEPS = 1500  # the demo's training budget (the preset's own `steps` is for full runs)
PRESET = Path(__file__).resolve().parents[1] / "configs" / "cpu_demo.json"  # the CPU preset the demo trains


def _preset() -> dict:
    if not PRESET.is_file():
        raise FileNotFoundError(f"{PRESET} not found: run the demo from a source checkout (`make demo`)")
    return json.loads(PRESET.read_text())


def _cli(name: str, args: list[str]) -> None:
    cmd = [str(Path(sys.executable).with_name(name)), *args]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def _policy_config(preset: dict, **overrides):
    from .configuration_neon import NeonConfig

    return NeonConfig(**{**{k: v for k, v in preset["policy"].items() if k != "type"}, **overrides})


def _per_task_success(eval_info: dict) -> dict[str, float]:
    """eval_info.json's per-group success, keyed by task (each task is its own group here)."""
    return {group: info["pc_success"] / 100 for group, info in eval_info["per_group"].items()}


def two_instructions(ckpt: Path, out: Path, image_size: int, seed: int = EVAL_SEED) -> list[dict]:
    """The same touch_object scene told to touch two different objects; a video of each run."""
    from lerobot.utils.io_utils import write_video

    from .evaluation.policy_actor import PolicyActor
    from .sim.env import NeonG1Env
    from .sim.rollout import run_episode

    env = NeonG1Env(task="touch_object", image_size=image_size, render_size=384)
    actor = PolicyActor(str(ckpt))
    env.reset(seed=seed)
    named = env.task_obj.slots()["object"]
    other = next(a for a in env.task_obj.alternatives() if a["object"] != named)
    runs = []
    out.mkdir(parents=True, exist_ok=True)
    for slots in (env.task_obj.slots(), other):
        frames: list = []
        render = lambda e, _, frames=frames: frames.append(e.render())  # noqa: E731
        info = run_episode(env, actor, seed, {"slots": slots}, on_step=render).info
        path = out / f"touch_{slots['object'].replace(' ', '_')}.mp4"
        write_video(path, frames, fps=env.metadata["render_fps"])
        executed = info.get("executed") or None
        runs.append(
            {
                "instruction": env.task_description,
                "success": bool(info["is_success"]),
                "touched": executed,
                "video": str(path),
            }
        )
    env.close()
    return runs


def run_demo(
    out: str,
    steps: int | None = None,
    extra: list[str] | None = None,
    scenes: int = 100,
    eval_episodes: int = 50,
) -> int:
    """`scenes` per task (touch_object records each once per object: 4x the episodes)."""
    from .data.feature_cache import build_feature_cache
    from .evaluation.suite_baselines import KINDS, chance_level, measure
    from .sim.record import record_suite

    t_start = time.perf_counter()
    preset = _preset()
    image = preset["policy"]["image_size"]
    steps = steps or STEPS
    work = Path(out)
    data, cache, train, evals = work / "data", work / "cache", work / "train", work / "eval"
    for p in (data, cache, train, evals):
        shutil.rmtree(p, ignore_errors=True)
    shutil.rmtree(work / ".data.parts", ignore_errors=True)

    print(f"[1/5] recording {scenes} expert scenes of each of {', '.join(TASKS)} in the G1 sim", flush=True)
    summary = record_suite(
        ",".join(TASKS),
        scenes,
        data,
        image_size=image,
        seed=1000,
        repo_id=REPO,
        workers=2,
        every_instruction=True,
    )
    print(summary, flush=True)

    print(f"[2/5] caching the frozen backbone's features ({preset['policy']['backbone']})", flush=True)
    build_feature_cache(_policy_config(preset), REPO, data, cache)

    print(
        f"[3/5] training the decoder from the cache: lerobot-train --config_path={PRESET.name} ({steps} steps)",
        flush=True,
    )
    _cli(
        "lerobot-train",
        [
            f"--config_path={PRESET}",
            f"--policy.feature_cache={cache}",
            f"--dataset.repo_id={REPO}",
            f"--dataset.root={cache / 'dataset'}",
            f"--steps={steps}",
            f"--save_freq={steps}",
            f"--policy.scheduler_decay_steps={steps}",
            f"--output_dir={train}",
            *(extra or []),
        ],
    )
    ckpt = train / "checkpoints" / "last" / "pretrained_model"

    print(
        f"[4/5] evaluating with lerobot-eval on {eval_episodes} held-out seeds per task, and the baselines",
        flush=True,
    )
    _cli(
        "lerobot-eval",
        [
            f"--policy.path={ckpt}",
            "--env.type=neon_g1",
            f"--env.task={','.join(TASKS)}",
            f"--env.image_size={image}",
            f"--eval.n_episodes={eval_episodes}",
            "--eval.batch_size=10",
            "--eval.use_async_envs=false",  # 10 env processes cost minutes to start on 2 cores
            f"--output_dir={evals}",
            "--policy.device=cpu",
            f"--seed={EVAL_SEED}",
        ],
    )
    trained = _per_task_success(json.loads((evals / "eval_info.json").read_text()))
    baselines = measure(list(TASKS), eval_episodes, EVAL_SEED, progress=False)

    print("[5/5] one scene, two instructions", flush=True)
    runs = two_instructions(ckpt, evals / "two_instructions", image)

    print("\n=== Neon demo ===")
    print(f"success over {eval_episodes} held-out episodes per task (seeds {EVAL_SEED}+):")
    print(f"| task | axis | Neon | {' | '.join(KINDS)} | chance |")
    print("|---|---|---|" + "---|" * (len(KINDS) + 1))
    for task in TASKS:
        b = baselines[task]
        cells = " | ".join(f"{b[k]:.0%}" for k in KINDS)
        chance = f"{b['chance']:.0%}" if chance_level(task) is not None else "-"  # names nothing to pick
        print(f"| {task} | {b['axis']} | {trained[task]:.0%} | {cells} | {chance} |")
    for r in runs:
        print(
            f"told {r['instruction']!r}: touched {r['touched'] or 'nothing'}"
            f"{' (success)' if r['success'] else ''} -> {r['video']}"
        )
    print(f"checkpoint: {ckpt}\nevaluation videos: {evals / 'videos'}")
    report = {
        "tasks": {
            t: {"neon": trained[t], **{k: baselines[t][k] for k in KINDS}, "chance": baselines[t]["chance"]}
            for t in TASKS
        },
        "two_instructions": [{k: r[k] for k in ("instruction", "touched", "success", "video")} for r in runs],
        "train_steps": steps,
        "demo_wall_clock_min": round((time.perf_counter() - t_start) / 60, 1),
    }
    print(json.dumps(report))
    return 0

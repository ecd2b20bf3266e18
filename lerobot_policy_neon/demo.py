"""`make demo`: the main job on its embedded default, end to end on a CPU.

1. record scripted-expert episodes of the G1 `reach` task in the MuJoCo sim (LeRobot v3 dataset),
2. cache the frozen CPU backbone's features (MobileNetV2 + MiniLM) with `neon cache-features`,
3. train Neon's decoder from the cache with the unchanged `lerobot-train`,
4. evaluate the trained checkpoint and an untrained one (same config, random decoder) with
   `lerobot-eval --env.type=neon_g1` on the same held-out seeds, and print both success rates.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = "neon/sim_reach"
TASK = "reach"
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


def _untrained_checkpoint(preset: dict, cache: Path, dataset_root: Path, out: Path) -> Path:
    """The same policy config with a freshly initialised decoder: the baseline the demo must beat."""
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from .data.feature_cache import fill_features
    from .modeling_neon import NeonPolicy
    from .processor_neon import make_neon_pre_post_processors

    meta = LeRobotDatasetMetadata(REPO, root=dataset_root)
    cfg = _policy_config(preset, feature_cache=str(cache))
    fill_features(cfg, meta)
    policy = NeonPolicy(cfg, dataset_meta=meta)
    pre, post = make_neon_pre_post_processors(cfg, meta.stats)
    for obj in (policy, pre, post):
        obj.save_pretrained(out)
    return out


def _eval(ckpt: Path, out: Path, n_episodes: int, seed: int, image_size: int) -> dict:
    _cli(
        "lerobot-eval",
        [
            f"--policy.path={ckpt}",
            "--env.type=neon_g1",
            f"--env.task={TASK}",
            f"--env.image_size={image_size}",
            f"--eval.n_episodes={n_episodes}",
            "--eval.batch_size=10",
            f"--output_dir={out}",
            "--policy.device=cpu",
            f"--seed={seed}",
        ],
    )
    return json.loads((out / "eval_info.json").read_text())["overall"]


def run_demo(
    out: str,
    steps: int | None = None,
    extra: list[str] | None = None,
    episodes: int = 150,
    eval_episodes: int = 50,
) -> int:
    from .data.feature_cache import build_feature_cache
    from .sim.record import record_expert

    t_start = time.perf_counter()
    preset = _preset()
    image = preset["policy"]["image_size"]
    steps = steps or preset["steps"]
    work = Path(out)
    data, cache, train, evals = work / "sim_reach", work / "cache", work / "train", work / "eval"
    for p in (data, cache, train, evals):
        shutil.rmtree(p, ignore_errors=True)

    print(f"[1/4] recording {episodes} expert episodes of '{TASK}' in the G1 sim", flush=True)
    counts = record_expert(data, TASK, episodes, image_size=image, seed=1000, repo_id=REPO)
    print(counts, flush=True)

    print(f"[2/4] caching the frozen backbone's features ({preset['policy']['backbone']})", flush=True)
    build_feature_cache(_policy_config(preset), REPO, data, cache)

    print(
        f"[3/4] training the decoder from the cache: lerobot-train --config_path={PRESET.name} ({steps} steps)",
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

    print(f"[4/4] evaluating in the sim with lerobot-eval ({eval_episodes} held-out seeds each)", flush=True)
    trained = _eval(ckpt, evals / "trained", eval_episodes, seed=5000, image_size=image)
    untrained_ckpt = _untrained_checkpoint(preset, cache, data, work / "untrained")
    untrained = _eval(untrained_ckpt, evals / "untrained", eval_episodes, seed=5000, image_size=image)
    report = {
        "task": TASK,
        "eval_episodes": eval_episodes,
        "trained_pc_success": trained["pc_success"],
        "untrained_pc_success": untrained["pc_success"],
        "train_steps": steps,
        "demo_wall_clock_min": round((time.perf_counter() - t_start) / 60, 1),
    }
    print("\n=== Neon demo ===")
    print(
        f"success on '{TASK}' over {eval_episodes} held-out episodes: trained {trained['pc_success']:.0f}% vs "
        f"untrained {untrained['pc_success']:.0f}%"
    )
    print(f"checkpoint: {ckpt}")
    videos = trained.get("video_paths") or []
    print(f"evaluation videos: {Path(videos[0]).parent if videos else evals / 'trained' / 'videos'}")
    print(json.dumps(report))
    return 0

"""`neon synth generate spec.yaml --out <dataset>`: the scripted expert (or a checkpoint given as
the spec's `policy`) in randomised scenes.

Work is split into parts of `episodes_per_part` episode slots per task. Each part is a complete
LeRobot dataset written to a temporary folder and renamed when done, so an interrupted run resumes
with the parts that are missing (nothing is computed twice, no part is half-written); parts run in
parallel worker processes. When every part exists they are merged with LeRobot's
`aggregate_datasets` into `<out>`, with `meta/provenance.jsonl` (one line per episode: spec hash,
seed, attempt, sampled variation values, generator version, template, instruction, success) and
`meta/synth_spec.json`.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import shutil
from importlib.metadata import version
from pathlib import Path

from tqdm import tqdm

from ..feature_keys import OBS_EEF, OBS_LIDAR
from .spec import SynthSpec, load_spec

GENERATOR = f"lerobot_policy_neon {version('lerobot_policy_neon')} synth"


def slot_seed(spec_seed: int, task: str, slot: int, attempt: int) -> int:
    h = hashlib.sha256(f"{spec_seed}/{task}/{slot}/{attempt}".encode()).digest()
    return int.from_bytes(h[:4], "little") & 0x7FFFFFFF


def _parts(spec: SynthSpec) -> list[tuple[str, int, int]]:
    """(task, first slot, last slot + 1) per part, in dataset order."""
    out = []
    for t in spec.tasks:
        for lo in range(0, t.episodes, spec.episodes_per_part):
            out.append((t.task, lo, min(t.episodes, lo + spec.episodes_per_part)))
    return out


def _reads_lidar(checkpoint: str) -> bool:
    config = json.loads((Path(checkpoint) / "config.json").read_text())
    return OBS_LIDAR in config.get("input_features", {})


def _part_name(task: str, lo: int) -> str:
    return f"{task}-{lo:06d}"


def _generate_part(args) -> dict:
    spec_dict, task, lo, hi, part_dir = args
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from ..sim.dataset_features import dataset_features, sim_video_encoder
    from ..sim.env import NeonG1Env
    from ..sim.expert import ExpertActor
    from ..sim.rollout import run_episode
    from .spec import spec_from_dict

    spec = spec_from_dict(spec_dict)
    tspec = next(t for t in spec.tasks if t.task == task)
    if spec.policy:
        from ..evaluation.policy_actor import PolicyActor

        actor = PolicyActor(spec.policy)
        inputs = actor.policy.config.input_features  # the env gives what the checkpoint reads
        eef, lidar_points = OBS_EEF in inputs, inputs[OBS_LIDAR].shape[0] if OBS_LIDAR in inputs else 0
    else:
        actor, eef, lidar_points = None, False, 0
    env = NeonG1Env(
        task=task,
        control_mode=spec.control_mode,
        fps=spec.fps,
        image_size=spec.image_size,
        cameras=tuple(spec.cameras),
        variations=spec.variations,
        eef_state=eef,
        lidar=lidar_points > 0,
    )
    if tspec.templates:
        env.task_obj.templates = tuple(tspec.templates)
    actor = actor or ExpertActor(env)
    part_dir = Path(part_dir)
    tmp = part_dir.with_name(part_dir.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    ds = LeRobotDataset.create(
        repo_id=f"neon/synth_{spec.name}_{part_dir.name}",
        fps=spec.fps,
        root=tmp,
        robot_type="unitree_g1",
        features=dataset_features(spec.control_mode, spec.image_size, env.cameras, eef, lidar_points),
        use_videos=True,
        rgb_encoder=sim_video_encoder(),
    )
    provenance, failures = [], 0
    for slot in range(lo, hi):
        for attempt in range(spec.max_attempts):
            seed = slot_seed(spec.seed, task, slot, attempt)
            # every_instruction: the same scene once per thing its instruction could name
            env.reset(seed=seed)
            meanings = env.task_obj.alternatives() if spec.every_instruction else [None]
            episodes = [
                run_episode(
                    env,
                    actor,
                    seed,
                    options={"slots": m} if m else None,
                    settle_steps=spec.settle_steps,
                    record=True,
                )
                for m in meanings
            ]
            if all(e.success for e in episodes) or spec.keep_failures:
                break
            failures += 1
        else:
            continue  # every attempt failed: the slot stays empty (counted in the report)
        for meaning, episode in zip(meanings, episodes, strict=True):
            env.reset(seed=seed, options={"slots": meaning} if meaning else None)  # the scene as recorded
            for f in episode.frames:
                ds.add_frame(f)
            ds.save_episode()
            provenance.append(
                {
                    "task": task,
                    "slot": slot,
                    "seed": seed,
                    "attempt": attempt,
                    "options": {"slots": meaning} if meaning else None,  # what a replay must pass to reset
                    "spec_hash": spec.hash,
                    "generator": f"{GENERATOR}/policy:{spec.policy}"
                    if spec.policy
                    else f"{GENERATOR}/expert",
                    "template": env.task_obj.template,
                    "instruction": env.task_description,
                    "variation": env.variation,
                    "task_info": env.task_obj.info(),
                    "slots": env.task_obj.slots(),  # what the instruction names: its meaning
                    "success": episode.success,
                    "steps": len(episode.frames),
                }
            )
    ds.finalize()
    env.close()
    (tmp / "provenance.jsonl").write_text("".join(json.dumps(p) + "\n" for p in provenance))
    tmp.rename(part_dir)
    return {"part": part_dir.name, "episodes": len(provenance), "failed_attempts": failures}


def generate(
    spec: SynthSpec | str | Path,
    out: str | Path,
    workers: int = 1,
    progress: bool = True,
    repo_id: str | None = None,
) -> dict:
    """Generate (or finish generating) the dataset a spec (or a spec YAML) describes."""
    from lerobot.datasets.aggregate import aggregate_datasets

    spec = spec if isinstance(spec, SynthSpec) else load_spec(spec)
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new folder (a finished dataset is never overwritten)")
    parts_dir = out.with_name(f".{out.name}.parts")
    parts_dir.mkdir(parents=True, exist_ok=True)
    stamp = parts_dir / "spec_hash"
    if stamp.is_file() and stamp.read_text() != spec.hash:
        raise ValueError(
            f"{parts_dir} holds parts of another spec (hash {stamp.read_text()}, this one {spec.hash}); "
            "delete it or use another --out"
        )
    stamp.write_text(spec.hash)
    parts = _parts(spec)
    if len(parts) > 1 and spec.policy and _reads_lidar(spec.policy):
        raise ValueError(
            f"{spec.policy} reads {OBS_LIDAR!r}, a 2-D feature that LeRobot 0.6.1's aggregate_datasets "
            f"cannot merge across parts; generate one part (one task, episodes_per_part >= its episodes), "
            f"not {len(parts)}"
        )
    todo = [
        (spec.to_dict(), task, lo, hi, str(parts_dir / _part_name(task, lo)))
        for task, lo, hi in parts
        if not (parts_dir / _part_name(task, lo)).is_dir()
    ]
    resumed = len(parts) - len(todo)
    bar = tqdm(
        total=len(parts), initial=resumed, desc=f"generating {spec.name}", unit="part", disable=not progress
    )
    results = []
    if workers > 1 and len(todo) > 1:
        with mp.get_context("spawn").Pool(workers) as pool:
            for r in pool.imap_unordered(_generate_part, todo):
                results.append(r)
                bar.update(1)
    else:
        for args in todo:
            results.append(_generate_part(args))
            bar.update(1)
    bar.close()

    roots = [parts_dir / _part_name(task, lo) for task, lo, _ in parts]
    roots = [r for r in roots if (r / "provenance.jsonl").read_text().strip()]  # parts with episodes
    if not roots:
        raise RuntimeError(f"the expert produced no episode for {spec.name}: every attempt failed")
    tmp = out.with_name(f".{out.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    if len(roots) == 1:  # nothing to merge
        shutil.copytree(roots[0], tmp)
    else:
        aggregate_datasets(
            repo_ids=[f"neon/synth_{spec.name}_{r.name}" for r in roots],
            aggr_repo_id=repo_id or f"neon/synth_{spec.name}",
            roots=roots,
            aggr_root=tmp,
        )
    provenance = [
        json.loads(line) for r in roots for line in (r / "provenance.jsonl").read_text().splitlines()
    ]
    for i, p in enumerate(provenance):
        p["episode_index"] = i
    (tmp / "meta" / "provenance.jsonl").write_text("".join(json.dumps(p) + "\n" for p in provenance))
    (tmp / "meta" / "synth_spec.json").write_text(json.dumps({"hash": spec.hash, **spec.to_dict()}, indent=2))
    tmp.rename(out)
    shutil.rmtree(parts_dir)
    wanted = sum(t.episodes for t in spec.tasks)
    return {
        "dataset": str(out),
        "episodes": len(provenance),
        "slots": wanted,
        "empty_slots": wanted - len({(p["task"], p["slot"]) for p in provenance}),
        "failed_attempts": sum(r["failed_attempts"] for r in results),
        "parts_resumed": resumed,
        "spec_hash": spec.hash,
    }

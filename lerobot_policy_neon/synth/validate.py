"""`neon synth validate <dataset> --out <accepted>`: the physics filter.

Replays each episode's actions in the sim scene its provenance describes (task, seed, variation
values) and rejects it, with a reason, when a commanded target leaves the joint range, a target
moves faster than the speed limit, a contact penetrates deeper than `penetration_m`, the robot falls
(whole_body), or the task's own success test fails at the end. Episodes without provenance cannot
be replayed and are rejected as `no_provenance`. Accepted episodes are written with LeRobot's own
`delete_episodes` (rows, videos and stats re-indexed), plus `meta/validation_report.json`.
"""

from __future__ import annotations

import json
import shutil
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

from ..data.provenance import read_provenance
from ..g1.embodiment import JOINT_BY_KEY, limits

REASONS = (
    "non_finite",
    "joint_limit",
    "velocity_limit",
    "penetration",
    "fall",
    "task_failed",
    "no_provenance",
)


class NothingAccepted(RuntimeError):
    """Every episode was rejected: no dataset is written; `report` says why."""

    def __init__(self, message: str, report: dict):
        super().__init__(message)
        self.report = report


@dataclass
class FilterConfig:
    limit_tol: float = 1e-3  # rad beyond a joint limit that counts as exceeding it
    max_joint_speed: float = 3.3  # rad/s between targets: the expert IK limit (3.0) + 10%; URDF caps too
    penetration_m: float = 0.01  # deepest tolerated contact penetration


def _speed_caps(names, cfg: FilterConfig) -> np.ndarray:
    return np.array(
        [min(cfg.max_joint_speed, JOINT_BY_KEY[n].velocity) if n in JOINT_BY_KEY else np.inf for n in names]
    )


def check_actions(actions: np.ndarray, names, fps: float, cfg: FilterConfig) -> tuple[str, str] | None:
    """Checks that need no replay: finite, inside joint limits, under the speed limit."""
    if not np.isfinite(actions).all():
        step = int(np.argwhere(~np.isfinite(actions))[0, 0])
        return "non_finite", f"NaN/inf action at step {step}"
    lo, hi = limits(list(names))
    out = (actions < lo - cfg.limit_tol) | (actions > hi + cfg.limit_tol)
    if out.any():
        t, j = np.argwhere(out)[0]
        return (
            "joint_limit",
            f"{names[j]} = {actions[t, j]:.3f} at step {t}, limits [{lo[j]:.3f}, {hi[j]:.3f}]",
        )
    speed = np.abs(np.diff(actions, axis=0)) * fps
    over = speed > _speed_caps(names, cfg)
    if over.any():
        t, j = np.argwhere(over)[0]
        return (
            "velocity_limit",
            f"{names[j]} target moves {speed[t, j]:.2f} rad/s at step {t + 1}, limit {_speed_caps(names, cfg)[j]:.2f}",
        )
    return None


def _deepest_contact(model, data) -> tuple[float, str]:
    deepest, where = 0.0, ""
    for i in range(data.ncon):
        c = data.contact[i]
        if -c.dist > deepest:
            g1 = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, c.geom1) or f"geom{c.geom1}"
            g2 = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, c.geom2) or f"geom{c.geom2}"
            b1 = model.body(model.geom_bodyid[c.geom1]).name
            b2 = model.body(model.geom_bodyid[c.geom2]).name
            deepest, where = -c.dist, f"{b1}/{g1} into {b2}/{g2}"
    return deepest, where


def replay(env, actions: np.ndarray, prov: dict, cfg: FilterConfig) -> tuple[str, str] | None:
    env.reset(
        seed=int(prov["seed"]), options={"variation": prov.get("variation"), **(prov.get("options") or {})}
    )
    info = {"is_success": False}
    for t, a in enumerate(actions):
        _, _, _, _, info = env.step(a)
        depth, where = _deepest_contact(env.model, env.data)
        if depth > cfg.penetration_m:
            return "penetration", f"{depth * 100:.1f} cm ({where}) at step {t}"
        if info["fell"]:
            return "fall", f"pelvis fell at step {t}"
    if not info["is_success"]:
        return "task_failed", f"{prov['task']!r} success test false after {len(actions)} steps"
    return None


def validate(
    src: str | Path, out: str | Path, cfg: FilterConfig | None = None, progress: bool = True
) -> dict:
    from lerobot.datasets.dataset_tools import delete_episodes
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from ..data.layout import DatasetLayout
    from ..sim.env import NeonG1Env

    cfg = cfg or FilterConfig()
    src, out = Path(src), Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new folder")
    layout = DatasetLayout(src)
    names = list(layout.features["action"]["names"])
    control_mode = _control_mode(names)
    provenance = {p["episode_index"]: p for p in read_provenance(src)}
    envs: dict[str, NeonG1Env] = {}
    verdicts = []
    for ep in tqdm(layout.episode_indices(), desc="physics filter", disable=not progress, unit="episode"):
        actions = np.stack(layout.episode_rows(ep)["action"].to_numpy()).astype(np.float64)
        prov = provenance.get(ep)
        verdict = check_actions(actions, names, layout.fps, cfg)
        if verdict is None and prov is None:
            verdict = ("no_provenance", "no meta/provenance.jsonl entry: the scene cannot be rebuilt")
        if verdict is None:
            if prov["task"] not in envs:
                envs[prov["task"]] = NeonG1Env(
                    task=prov["task"], control_mode=control_mode, fps=int(layout.fps), cameras=()
                )
            verdict = replay(envs[prov["task"]], actions, prov, cfg)
        verdicts.append(
            {
                "episode_index": ep,
                "accepted": verdict is None,
                "reason": verdict and verdict[0],
                "detail": verdict and verdict[1],
            }
        )
    for env in envs.values():
        env.close()
    rejected = [v["episode_index"] for v in verdicts if not v["accepted"]]
    kept = [v["episode_index"] for v in verdicts if v["accepted"]]
    report = {
        "source": str(src),
        "episodes": len(verdicts),
        "accepted": len(kept),
        "yield": len(kept) / len(verdicts),
        "reasons": dict(Counter(v["reason"] for v in verdicts if v["reason"])),
        "config": asdict(cfg),
        "episodes_detail": verdicts,
    }
    if not kept:
        raise NothingAccepted(f"every episode of {src} was rejected: {report['reasons']}", report)
    repo_id = json.loads((src / "meta" / "info.json").read_text()).get("repo_id") or f"neon/{src.name}"
    tmp = out.with_name(f".{out.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    if rejected:
        source = LeRobotDataset(f"neon/{src.name}", root=src, video_backend="pyav")
        delete_episodes(source, rejected, output_dir=tmp, repo_id=f"{repo_id}_validated")
    else:
        shutil.copytree(src, tmp)
    if provenance:
        lines = [
            dict(provenance[old], episode_index=new, source_episode=old)
            for new, old in enumerate(kept)
            if old in provenance
        ]
        (tmp / "meta" / "provenance.jsonl").write_text("".join(json.dumps(p) + "\n" for p in lines))
    (tmp / "meta" / "validation_report.json").write_text(json.dumps(report, indent=2))
    tmp.rename(out)
    return report


def _control_mode(names: list[str]) -> str:
    from ..g1.embodiment import CONTROL_MODES

    for mode, mode_names in CONTROL_MODES.items():
        if list(mode_names) == names:
            return mode
    raise ValueError(f"the dataset's action names match no G1 control mode: {names[:4]}...")

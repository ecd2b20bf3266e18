"""Roll the scripted expert in the sim and write a LeRobot v3 dataset (video, state, action, task).

Feature keys match what `lerobot-eval --env.type=neon_g1` feeds a policy, and the state/action
names follow LeRobot's unitree_g1 keys, so the same training command works on sim and real data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..g1.embodiment import action_names


def dataset_features(
    control_mode: str,
    image_size: int,
    cameras=("ego_view",),
    eef_state: bool = False,
    lidar_points: int = 0,
) -> dict:
    names = list(action_names(control_mode))
    feats = {
        f"observation.images.{c}": {
            "dtype": "video",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channels"],
        }
        for c in cameras
    }
    feats["observation.state"] = {"dtype": "float32", "shape": (len(names),), "names": names}
    feats["action"] = {"dtype": "float32", "shape": (len(names),), "names": names}
    if eef_state:
        feats["observation.eef_state"] = {
            "dtype": "float32",
            "shape": (14,),
            "names": [
                f"{s}_hand.{k}" for s in ("left", "right") for k in ("x", "y", "z", "qw", "qx", "qy", "qz")
            ],
        }
    if lidar_points:
        feats["observation.lidar"] = {
            "dtype": "float32",
            "shape": (lidar_points, 4),
            "names": ["point", "xyzi"],
        }
    return feats


def frame_from_obs(obs: dict, action: np.ndarray, task: str) -> dict:
    frame = {f"observation.images.{c}": img for c, img in obs["pixels"].items()}
    frame["observation.state"] = obs["agent_pos"].astype(np.float32)
    for key, value in obs.get("robot_state", {}).items():  # eef_state, lidar
        frame[f"observation.{key}"] = np.asarray(value, dtype=np.float32)
    frame["action"] = np.asarray(action, dtype=np.float32)
    frame["task"] = task
    return frame


def actor_episode(
    env, actor, seed: int, options: dict | None = None, settle_steps: int = 0
) -> tuple[list[dict], bool]:
    """One episode from `env.reset(seed)` driven by `actor` (reset(env), act(env, obs)):
    LeRobot frames and the success flag. With `settle_steps`, recording goes on that many steps
    after success, holding the last targets, so the transitions that completed the task are
    followed by frames showing it (an inverse dynamics model needs the frame after an action to
    label it)."""
    obs, _ = env.reset(seed=seed, options=options)
    actor.reset(env)
    frames, reached, extra, info, action = [], False, 0, {"is_success": False}, None
    for _ in range(env.task_obj.max_steps + settle_steps):
        if not reached and len(frames) >= env.task_obj.max_steps:
            break  # out of time: settle steps only follow a success
        action = action if reached else actor.act(env, obs)  # settling holds the last targets
        frames.append(frame_from_obs(obs, action, env.task_description))
        obs, _, _, _, info = env.step(action)
        if info.get("fell"):
            break
        if reached or info["is_success"]:
            if extra >= settle_steps:
                break
            reached, extra = True, extra + 1
    # success is judged on the state the recording ends in (what a replay of it must reproduce)
    return frames, bool(info["is_success"]) and not info.get("fell")


def record_expert(
    root: str | Path,
    task: str,
    n_episodes: int,
    *,
    control_mode: str = "arms_only",
    image_size: int = 128,
    fps: int = 10,
    seed: int = 0,
    repo_id: str | None = None,
    eef_state: bool = False,
    lidar: bool = False,
    only_successes: bool = True,
    progress: bool = True,
) -> dict:
    """Record `n_episodes` expert episodes (seeds seed, seed+1, ...); failed ones are skipped
    (and reported) unless only_successes is False. Returns counts."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from .env import NeonG1Env
    from .expert import ExpertActor

    env = NeonG1Env(
        task=task, control_mode=control_mode, fps=fps, image_size=image_size, eef_state=eef_state, lidar=lidar
    )
    expert = ExpertActor(env)
    ds = LeRobotDataset.create(
        repo_id=repo_id or f"neon/sim_{task}",
        fps=fps,
        root=root,
        robot_type="unitree_g1",
        features=dataset_features(
            control_mode, image_size, env.cameras, eef_state, env.lidar.n if lidar else 0
        ),
        use_videos=True,
    )
    kept = failed = 0
    seed_i = seed
    bar = tqdm(total=n_episodes, desc=f"recording {task}", disable=not progress)
    while kept < n_episodes:
        frames, success = actor_episode(env, expert, seed_i)
        seed_i += 1
        if success or not only_successes:
            for f in frames:
                ds.add_frame(f)
            ds.save_episode()
            kept += 1
            bar.update(1)
        else:
            failed += 1
            if failed > n_episodes:
                raise RuntimeError(
                    f"the expert failed {failed} episodes of {task!r}; the task setup is broken"
                )
    bar.close()
    ds.finalize()
    env.close()
    return {"episodes": kept, "expert_failures_skipped": failed, "frames": ds.num_frames}

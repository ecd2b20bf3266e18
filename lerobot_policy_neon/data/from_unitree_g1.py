"""Convert a dataset recorded with LeRobot's own `unitree_g1` robot into Neon's layout, by name.

LeRobot's robot records `observation.state` = the 29 `<joint>.q` in SDK order, and `action` = the
14 arm `.q` + `remote.lx/ly/rx/ry` with a locomotion controller (or the 29 `.q` without one). Neon's
state and action both follow the control mode's names: arm (and waist) joints, then the
locomotion commands vx = ly, vy = -lx, yaw rate = -rx (LeRobot's GR00T/Holosoma mapping). The
state of a command is the command in force, i.e. the previous frame's (0 at an episode start),
which is what the `neon_g1` robot reports on the real G1. Cameras and tasks are kept.

    neon data from-unitree-g1 <src root> --repo-id me/g1_raw --out data/g1_neon [--control-mode arms_only]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..g1.embodiment import COMMAND_BY_KEY, action_names

REMOTE_TO_COMMAND = {
    "loco.vx": ("remote.ly", 1.0),
    "loco.vy": ("remote.lx", -1.0),
    "loco.yaw_rate": ("remote.rx", -1.0),
}


def _names(meta, key: str) -> list[str]:
    names = meta.features[key].get("names")
    if isinstance(names, dict):
        names = next(iter(names.values()))
    if not names:
        raise ValueError(f"{key!r} has no per-dimension names: cannot map it to Neon's layout by name")
    return list(names)


def convert_unitree_g1_dataset(
    src_root: str | Path,
    repo_id: str,
    out: str | Path,
    control_mode: str = "arms_only",
    out_repo_id: str | None = None,
    progress: bool = True,
) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    src = LeRobotDataset(repo_id, root=src_root, video_backend="pyav")
    state_names, act_names = _names(src.meta, "observation.state"), _names(src.meta, "action")
    target = list(action_names(control_mode))
    need_state = [n for n in target if n not in COMMAND_BY_KEY and n not in state_names]
    need_act = [n for n in target if n not in COMMAND_BY_KEY and n not in act_names]
    need_act += [
        REMOTE_TO_COMMAND[n][0]
        for n in target
        if n in COMMAND_BY_KEY and REMOTE_TO_COMMAND[n][0] not in act_names
    ]
    if need_state or need_act:
        raise KeyError(
            f"cannot build control_mode={control_mode!r}: state lacks {need_state}, action lacks "
            f"{need_act} (source state {state_names[:3]}..., action {act_names})"
        )
    s_idx = {n: state_names.index(n) for n in target if n not in COMMAND_BY_KEY}
    a_idx = {n: act_names.index(n) for n in target if n not in COMMAND_BY_KEY}
    r_idx = {
        n: (act_names.index(REMOTE_TO_COMMAND[n][0]), REMOTE_TO_COMMAND[n][1])
        for n in target
        if n in COMMAND_BY_KEY
    }
    feats = {k: v for k, v in src.meta.features.items() if v["dtype"] in ("video", "image")}
    feats["observation.state"] = {"dtype": "float32", "shape": (len(target),), "names": target}
    feats["action"] = {"dtype": "float32", "shape": (len(target),), "names": target}
    dst = LeRobotDataset.create(
        repo_id=out_repo_id or f"{repo_id}_neon",
        fps=src.fps,
        root=out,
        robot_type="unitree_g1",
        features=feats,
        use_videos=bool(src.meta.video_keys),
    )
    cams = list(src.meta.camera_keys)
    bar = tqdm(total=src.num_frames, desc="converting", disable=not progress, unit="frame")
    for ep in range(src.num_episodes):
        lo, hi = (
            int(src.meta.episodes["dataset_from_index"][ep]),
            int(src.meta.episodes["dataset_to_index"][ep]),
        )
        prev_cmd = {n: 0.0 for n in r_idx}
        for i in range(lo, hi):
            item = src[i]
            state, act = item["observation.state"].numpy(), item["action"].numpy()
            cmd = {n: sign * float(act[j]) for n, (j, sign) in r_idx.items()}
            frame = {
                "observation.state": np.array(
                    [state[s_idx[n]] if n in s_idx else prev_cmd[n] for n in target], dtype=np.float32
                ),
                "action": np.array(
                    [act[a_idx[n]] if n in a_idx else cmd[n] for n in target], dtype=np.float32
                ),
                "task": item["task"],
            }
            for c in cams:  # float CHW in [0, 1] -> uint8 HWC
                frame[c] = (item[c].clamp(0, 1) * 255).round().to(torch.uint8).permute(1, 2, 0).numpy()
            dst.add_frame(frame)
            prev_cmd = cmd
            bar.update(1)
        dst.save_episode()
    bar.close()
    dst.finalize()
    return {"episodes": dst.num_episodes, "frames": dst.num_frames, "names": target}

"""`neon data eef-stats ROOT`: the relative end-effector action statistics `action_space=relative_eef`
normalises with, written into the dataset's meta/stats.json next to LeRobot's own entries."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..g1.relative_eef import relative_eef_names, relative_eef_stats
from ..processor_eef import RELATIVE_EEF_STATS_KEY
from .layout import DatasetLayout


def write_relative_eef_stats(root: str | Path, chunk_size: int = 16) -> dict:
    """Compute the statistics over every frame's chunk (as training samples them) and store them
    under `action.relative_eef` in meta/stats.json. Returns {names, frames, stats}."""
    layout = DatasetLayout(root)
    names = layout.info["features"]["action"].get("names")
    state_names = layout.info["features"].get("observation.state", {}).get("names")
    if not names:
        raise ValueError(f"{root}: info.json gives no names for 'action'; the arm joints cannot be found")
    if state_names != names:
        raise ValueError(
            f"{root}: relative-EE actions are computed from observation.state with the action's joint "
            f"layout; the state names {state_names} differ from the action names {names}"
        )
    frames = [layout.episode_rows(ep) for ep in layout.episode_indices()]
    states = np.concatenate([np.stack(f["observation.state"].to_numpy()) for f in frames])
    actions = np.concatenate([np.stack(f["action"].to_numpy()) for f in frames])
    episodes = np.concatenate([f["episode_index"].to_numpy() for f in frames])
    stats = relative_eef_stats(states, actions, episodes, list(names), chunk_size)
    path = Path(root) / "meta" / "stats.json"
    all_stats = json.loads(path.read_text()) if path.is_file() else {}
    all_stats[RELATIVE_EEF_STATS_KEY] = {k: v.tolist() for k, v in stats.items()}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(all_stats, indent=4))
    tmp.replace(path)  # never a half-written stats.json
    return {"names": relative_eef_names(names), "frames": len(states), "stats": stats}

"""The GR00T embodiment layouts `neon groot export --embodiment` writes.

- `new_embodiment`: Neon's groups from the embodiment table (modality.py), plus a modality config
  file GR00T's fine-tuning takes as `--modality-config-path` (`meta/gr00t_modality_config.py`).
- `unitree_g1`: the state and action groups, keys and language column of GR00T's built-in G1
  config, built from the whole_body control mode by joint name. What the sim G1 lacks is filled by
  the rules in `FILLED` and listed in the export's `meta/neon_export.json`.
"""

from __future__ import annotations

import numpy as np

from ..g1.embodiment import JOINTS
from ..g1.mjcf import PELVIS_HEIGHT

EMBODIMENTS = ("new_embodiment", "unitree_g1")
G1_LANGUAGE_KEY = "human.task_description"
G1_HAND_DOF = 7
G1_STATE_GROUPS = ("left_leg", "right_leg", "waist", "left_arm", "right_arm", "left_hand", "right_hand")
G1_ACTION_GROUPS = (
    "left_arm",
    "right_arm",
    "left_hand",
    "right_hand",
    "waist",
    "base_height_command",
    "navigate_command",
)
FILLED = {
    "left_hand": "zeros: the sim G1 has no hand joints (GR00T's G1 config has 7 per hand)",
    "right_hand": "zeros: the sim G1 has no hand joints (GR00T's G1 config has 7 per hand)",
    "base_height_command": f"{PELVIS_HEIGHT} m every frame: the stand pose's pelvis height (Neon commands none)",
    "navigate_command": "zeros (vx, vy, yaw rate): the whole_body mode commands joints, not a walking controller",
}
DEFAULT_ACTION_HORIZON = {"new_embodiment": 16, "unitree_g1": 50}


def _group_names(group: str) -> list[str]:
    joints = [j.key for j in JOINTS if j.group == group]
    if joints:
        return joints
    width = {"base_height_command": 1, "navigate_command": 3}.get(group, G1_HAND_DOF)
    return [f"{group}.{i}" for i in range(width)]


def _fill(group: str, frames: int) -> np.ndarray:
    names = _group_names(group)
    if group == "base_height_command":
        return np.full((frames, 1), PELVIS_HEIGHT)
    return np.zeros((frames, len(names)))


def g1_layout(names: list[str], values: np.ndarray, groups: tuple[str, ...], column: str):
    """Re-concatenate a (frames, width) column in GR00T's G1 group order, by joint name.
    Returns (values, names, modality slices); a missing joint is an error naming it."""
    missing = [n for g in groups if g not in FILLED for n in _group_names(g) if n not in names]
    if missing:
        raise ValueError(
            f"--embodiment unitree_g1 builds GR00T's G1 groups from the whole_body control mode; "
            f"{column} lacks {missing[:6]}{' ...' if len(missing) > 6 else ''} (record with "
            f"control_mode=whole_body)"
        )
    parts, out_names, slices, start = [], [], {}, 0
    for g in groups:
        g_names = _group_names(g)
        if g in FILLED:
            parts.append(_fill(g, len(values)))
        else:
            parts.append(values[:, [names.index(n) for n in g_names]])
        out_names += g_names
        slices[g] = {"start": start, "end": start + len(g_names)}
        start += len(g_names)
    return np.concatenate(parts, axis=1), out_names, slices


def modality_config_py(modality: dict, language_column: str, action_horizon: int) -> str:
    """Python source registering the export's layout with GR00T (N1.6+ fine-tuning's
    `--modality-config-path`), written from modality.json (names GR00T's API, imports no Neon code)."""

    def rep(spec: dict) -> str:
        return "ABSOLUTE" if spec.get("absolute", True) else "RELATIVE"

    action_keys = list(modality["action"])
    configs = "".join(
        f"            ActionConfig(rep=ActionRepresentation.{rep(modality['action'][k])}, "
        f"type=ActionType.NON_EEF, format=ActionFormat.DEFAULT),  # {k}\n"
        for k in action_keys
    )
    return f'''"""GR00T modality config for this dataset, written by `neon groot export`.
Pass it to GR00T's fine-tuning as --modality-config-path (embodiment tag new_embodiment)."""

from gr00t.configs.data.embodiment_configs import register_modality_config
from gr00t.data.embodiment_tags import EmbodimentTag
from gr00t.data.types import ActionConfig, ActionFormat, ActionRepresentation, ActionType, ModalityConfig

config = {{
    "video": ModalityConfig(delta_indices=[0], modality_keys={list(modality["video"])!r}),
    "state": ModalityConfig(delta_indices=[0], modality_keys={list(modality["state"])!r}),
    "action": ModalityConfig(
        delta_indices=list(range({action_horizon})),
        modality_keys={action_keys!r},
        action_configs=[
{configs}        ],
    ),
    "language": ModalityConfig(delta_indices=[0], modality_keys=[{language_column!r}]),
}}

register_modality_config(config, embodiment_tag=EmbodimentTag.NEW_EMBODIMENT)
'''

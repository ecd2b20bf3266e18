"""meta/modality.json from per-dimension feature names.

G1 names map to the GR00T `unitree_g1` groups (left_leg, right_leg, waist, left_arm, right_arm, and
`navigate_command` for the locomotion commands); other names use their prefix before the last dot
("left_arm.3" -> left_arm); names without one fall into a single group named after the column.
Each group is one contiguous slice; a group that appears in two runs gets a numbered second key.
"""

from __future__ import annotations

from ..g1.embodiment import COMMAND_BY_KEY, JOINT_BY_KEY

LANGUAGE_KEY = "human.action.task_description"


def group_label(name: str, fallback: str) -> str:
    if name in JOINT_BY_KEY:
        return JOINT_BY_KEY[name].group
    if name in COMMAND_BY_KEY:
        return "navigate_command"
    return name.rsplit(".", 1)[0] if "." in name else fallback


def slices(names: list[str], fallback: str) -> dict[str, dict]:
    out: dict[str, dict] = {}
    start = 0
    for i in range(1, len(names) + 1):
        if i == len(names) or group_label(names[i], fallback) != group_label(names[start], fallback):
            label, k = group_label(names[start], fallback), 2
            key = label
            while key in out:
                key, k = f"{label}_{k}", k + 1
            out[key] = {"start": start, "end": i}
            start = i
    return out


def names_from_slices(groups: dict[str, dict], width: int, original: list[str] | None) -> list[str]:
    """Per-dimension names `<group>.<i>` from modality slices; dims no slice covers keep their name."""
    names = list(original) if original and len(original) == width else [f"dim_{i}" for i in range(width)]
    for group, s in groups.items():
        for i in range(s["start"], s["end"]):
            names[i] = f"{group}.{i - s['start']}"
    return names


def build_modality(features: dict, absolute: bool = True) -> dict:
    """modality.json for a Neon/LeRobot dataset: state and action groups, cameras, language."""

    def names(key):
        n = features[key].get("names")
        return list(n) if n else [f"{key}_{i}" for i in range(int(features[key]["shape"][0]))]

    action = slices(names("action"), "action")
    for spec in action.values():
        spec["absolute"] = absolute
    return {
        "state": slices(names("observation.state"), "state"),
        "action": action,
        "video": {
            k.removeprefix("observation.images."): {"original_key": k}
            for k, f in features.items()
            if f.get("dtype") == "video"
        },
        "annotation": {LANGUAGE_KEY: {}},
    }

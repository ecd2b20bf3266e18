"""The LeRobot dataset features of a G1 recording: cameras, state, action, optional EEF and LiDAR.
Keys match what `lerobot-eval --env.type=neon_g1` feeds a policy; names follow LeRobot's unitree_g1."""

from __future__ import annotations

from ..feature_keys import OBS_EEF, OBS_LIDAR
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
        feats[OBS_EEF] = {
            "dtype": "float32",
            "shape": (14,),
            "names": [
                f"{s}_hand.{k}" for s in ("left", "right") for k in ("x", "y", "z", "qw", "qx", "qy", "qz")
            ],
        }
    if lidar_points:
        feats[OBS_LIDAR] = {
            "dtype": "float32",
            "shape": (lidar_points, 4),
            "names": ["point", "xyzi"],
        }
    return feats

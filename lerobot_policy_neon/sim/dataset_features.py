"""The LeRobot dataset features of a G1 recording: cameras, state, action, optional EEF and LiDAR.
Keys match what `lerobot-eval --env.type=neon_g1` feeds a policy; names follow LeRobot's unitree_g1."""

from __future__ import annotations

from ..feature_keys import OBS_EEF, OBS_LIDAR
from ..g1.embodiment import action_names


def sim_video_encoder():
    """Lossless H.264 (4:4:4, crf 0) for rendered cameras, instead of LeRobot's default AV1 (4:2:0,
    crf 30). At 128 px the default's chroma subsampling and quantisation move a pixel by 0.012 on
    average (of 1.0), enough that a policy trained on the decoded frames picks another block of a
    similar colour when it later sees the raw renders `lerobot-eval` gives it (docs/benchmarks.md,
    language grounding). Lossless costs ~4.8 kB per 128 px frame, 4.5x the default.
    A real camera recorded with `lerobot-record` can get the same with
    `--dataset.rgb_encoder.vcodec=h264 --dataset.rgb_encoder.pix_fmt=yuv444p --dataset.rgb_encoder.crf=0`."""
    from lerobot.configs.video import RGBEncoderConfig

    return RGBEncoderConfig(vcodec="h264", pix_fmt="yuv444p", crf=0)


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

"""A LeRobot dataset's camera frames in order, one video decode per episode span.

`dataset[i]` decodes each frame on its own: PyAV seeks to the keyframe before it and decodes forward,
so reading an episode of n frames decodes up to n times what it needs. The feature cache reads every
frame once, in order; here each episode's run of frames is asked of LeRobot's `decode_video_frames`
in one call (one seek, one forward pass), with the timestamps and tolerance `dataset[i]` would use,
so the frames are the same.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from lerobot.datasets.video_utils import decode_video_frames


def decodes_by_episode(ds, cameras: list[str]) -> bool:
    """True when every camera is a (non-depth) video stream, which `frames_in_order` reads."""
    return all(c in ds.meta.video_keys and c not in ds.meta.depth_keys for c in cameras)


def frames_in_order(
    ds, cameras: list[str], lo: int, hi: int, backend: str = "pyav"
) -> Iterator[tuple[int, int, dict[str, torch.Tensor]]]:
    """(dataset index, episode index, {camera: (C, H, W) float frame}) for indices lo..hi-1, the
    frames as `ds[i]` gives them for a dataset opened with `video_backend=backend`."""
    table = ds.hf_dataset.select_columns(["timestamp", "episode_index"])[lo:hi]
    stamps = [float(t) for t in table["timestamp"]]
    episodes = [int(e) for e in table["episode_index"]]
    start = 0
    while start < len(episodes):
        ep = episodes[start]
        end = start
        while end < len(episodes) and episodes[end] == ep:
            end += 1
        row = ds.meta.episodes[ep]
        decoded = {}
        for cam in cameras:
            offset = row[f"videos/{cam}/from_timestamp"]
            path = ds.root / ds.meta.get_video_file_path(ep, cam)
            decoded[cam] = decode_video_frames(
                path, [offset + t for t in stamps[start:end]], ds.tolerance_s, backend
            )
        for j in range(end - start):
            yield lo + start + j, ep, {cam: decoded[cam][j] for cam in cameras}
        start = end

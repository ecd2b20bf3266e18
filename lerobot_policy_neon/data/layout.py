"""Read a dataset on disk in either layout: LeRobot v3 (shared parquet/mp4 files, episode ranges in
meta/episodes) or GR00T-flavoured LeRobot v2.x (one parquet and one mp4 per episode, jsonl meta).

Used by `neon data check` and the GR00T export, which must read datasets that LeRobot's loader
refuses (v2) or that may be broken (the point of checking them). Nothing here modifies files.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class EpisodeVideo:
    path: Path
    start_s: float  # first frame's time inside the file
    end_s: float  # end of the episode's span (exclusive)


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


class DatasetLayout:
    """Common view of a v3 or v2 dataset: info, tasks, episodes, rows and video spans."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        info_path = self.root / "meta" / "info.json"
        if not info_path.is_file():
            raise FileNotFoundError(f"{info_path} not found: {self.root} is not a LeRobot/GR00T dataset")
        self.info = json.loads(info_path.read_text())
        version = str(self.info.get("codebase_version", ""))
        if version.startswith("v3"):
            self.version = "v3"
        elif version.startswith("v2"):
            self.version = "v2"
        else:
            raise ValueError(f"{info_path}: codebase_version {version!r} is neither v2.x nor v3.x")
        self.fps = float(self.info["fps"])
        self.features: dict = self.info["features"]
        modality_path = self.root / "meta" / "modality.json"
        self.modality: dict | None = (
            json.loads(modality_path.read_text()) if modality_path.is_file() else None
        )
        self._cached_file: tuple[Path | None, pd.DataFrame | None] = (None, None)
        self.tasks = self._load_tasks()
        self.episodes = self._load_episodes()

    @property
    def video_keys(self) -> list[str]:
        return [k for k, f in self.features.items() if f.get("dtype") == "video"]

    # ------------------------------------------------------------------ meta
    def _load_tasks(self) -> dict[int, str]:
        if self.version == "v3":
            df = pd.read_parquet(self.root / "meta" / "tasks.parquet")
            return {int(i): str(t) for t, i in zip(df.index, df["task_index"], strict=True)}
        return {int(t["task_index"]): t["task"] for t in _jsonl(self.root / "meta" / "tasks.jsonl")}

    def _load_episodes(self) -> list[dict]:
        if self.version == "v3":
            files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
            df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
            return df.sort_values("episode_index").to_dict("records")
        return sorted(_jsonl(self.root / "meta" / "episodes.jsonl"), key=lambda e: e["episode_index"])

    # ------------------------------------------------------------------ rows
    def _v2_path(self, template_key: str, ep: int, **kw) -> Path:
        chunk = ep // int(self.info.get("chunks_size", 1000))
        rel = self.info[template_key].format(episode_chunk=chunk, episode_index=ep, **kw)
        return self.root / rel

    def episode_rows(self, ep: int) -> pd.DataFrame:
        if self.version == "v2":
            return pd.read_parquet(self._v2_path("data_path", ep))
        meta = self.episode_meta(ep)
        path = self.root / self.info["data_path"].format(
            chunk_index=int(meta["data/chunk_index"]), file_index=int(meta["data/file_index"])
        )
        if self._cached_file[0] != path:  # episodes share files: read each file once in a pass
            self._cached_file = (path, pd.read_parquet(path))
        df = self._cached_file[1]
        return df[df["episode_index"] == ep].reset_index(drop=True)

    def episode_meta(self, ep: int) -> dict:
        for e in self.episodes:
            if int(e["episode_index"]) == ep:
                return e
        raise KeyError(f"episode {ep} is not in {self.root}/meta (episodes {self.episode_indices()[:5]}...)")

    def episode_indices(self) -> list[int]:
        return [int(e["episode_index"]) for e in self.episodes]

    def video(self, ep: int, key: str) -> EpisodeVideo:
        meta = self.episode_meta(ep)
        if self.version == "v2":
            path = self._v2_path("video_path", ep, video_key=key)
            return EpisodeVideo(path, 0.0, float(meta["length"]) / self.fps)
        path = self.root / self.info["video_path"].format(
            video_key=key,
            chunk_index=int(meta[f"videos/{key}/chunk_index"]),
            file_index=int(meta[f"videos/{key}/file_index"]),
        )
        return EpisodeVideo(
            path, float(meta[f"videos/{key}/from_timestamp"]), float(meta[f"videos/{key}/to_timestamp"])
        )


def column_values(rows: pd.DataFrame, key: str) -> np.ndarray:
    """A parquet column as (frames, width) float64 (scalars, bools and fixed-size lists alike)."""
    return np.stack([np.asarray(v, dtype=np.float64).reshape(-1) for v in rows[key]])


def decode_span(video: EpisodeVideo, fps: float):
    """Yield the RGB frames (HxWx3 uint8) whose presentation time falls in the episode's span."""
    import av

    half = 0.5 / fps
    with av.open(str(video.path)) as container:
        stream = container.streams.video[0]
        if video.start_s > 0:
            container.seek(int(max(0.0, video.start_s - 1.0) * av.time_base), backward=True)
        for frame in container.decode(stream):
            t = float(frame.time)
            if t < video.start_s - half:
                continue
            if t >= video.end_s - half:
                break
            yield frame.to_ndarray(format="rgb24")

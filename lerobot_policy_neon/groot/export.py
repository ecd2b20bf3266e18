"""`neon groot export <v3 dataset> <out>`: GR00T-flavoured LeRobot v2.1.

Writes one parquet and one mp4 per episode (chunks of 1000), meta/info.json (v2.1), tasks.jsonl,
episodes.jsonl, episodes_stats.jsonl, stats.json (mean/std/min/max/q01/q99 per key, as GR00T N1.6+
loaders require) and meta/modality.json derived from the embodiment table (or the dataset's own
modality.json when it came from a GR00T import). Tabular values are copied unchanged; videos are
cut per episode and re-encoded (h264 by default, what GR00T's decoders read).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from ..data.layout import DatasetLayout
from .modality import LANGUAGE_KEY, build_modality
from .video import write_episode_video

CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
LANGUAGE_COLUMN = f"annotation.{LANGUAGE_KEY}"


def _plain(value):
    """Nested numpy (object arrays of arrays, as parquet returns them) -> JSON lists."""
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value] if value.dtype == object else value.tolist()
    return value.item() if isinstance(value, np.generic) else value


def _episode_stats(meta: dict, keys: list[str]) -> dict:
    """Unflatten v3's per-episode `stats/<key>/<stat>` columns."""
    out: dict = {}
    for col, value in meta.items():
        if not col.startswith("stats/"):
            continue
        _, key, stat = col.split("/", 2)
        if key in keys:
            out.setdefault(key, {})[stat] = _plain(value)
    return out


def _v2_features(features: dict) -> dict:
    out = {}
    for key, feat in features.items():
        feat = {k: v for k, v in feat.items() if k != "fps"}
        if feat.get("dtype") == "video" and "info" in feat:
            feat["video_info"] = feat.pop("info")
        out[key] = feat
    if LANGUAGE_COLUMN not in out:
        out[LANGUAGE_COLUMN] = {"dtype": "int64", "shape": [1], "names": None}
    return out


def export_groot(src: str | Path, out: str | Path, vcodec: str = "h264", progress: bool = True) -> dict:
    ds = DatasetLayout(src)
    if ds.version != "v3":
        raise ValueError(f"{src} is a {ds.version} dataset; `neon groot export` reads LeRobot v3")
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new folder (nothing is overwritten)")
    tmp = out.with_name(f".{out.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "meta").mkdir(parents=True)
    episodes_jsonl, stats_jsonl = [], []
    stat_keys = [k for k, f in ds.features.items() if f.get("dtype") not in ("string",)]
    for ep in tqdm(ds.episode_indices(), desc="exporting episodes", disable=not progress, unit="episode"):
        meta, rows = ds.episode_meta(ep), ds.episode_rows(ep)
        if LANGUAGE_COLUMN not in rows.columns:
            rows[LANGUAGE_COLUMN] = rows["task_index"]
        chunk = ep // CHUNKS_SIZE
        path = tmp / DATA_PATH.format(episode_chunk=chunk, episode_index=ep)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.Table.from_pandas(rows, preserve_index=False), path)
        for key in ds.video_keys:
            dst = tmp / VIDEO_PATH.format(episode_chunk=chunk, video_key=key, episode_index=ep)
            count = write_episode_video(ds.video(ep, key), ds.fps, dst, vcodec)
            if count != len(rows):
                raise ValueError(f"episode {ep} {key}: {count} video frames for {len(rows)} rows")
        episodes_jsonl.append(
            {"episode_index": ep, "tasks": list(meta["tasks"]), "length": int(meta["length"])}
        )
        stats_jsonl.append({"episode_index": ep, "stats": _episode_stats(meta, stat_keys)})
    n_eps, n_frames = len(episodes_jsonl), sum(e["length"] for e in episodes_jsonl)
    info = {
        "codebase_version": "v2.1",
        "robot_type": ds.info.get("robot_type"),
        "total_episodes": n_eps,
        "total_frames": n_frames,
        "total_tasks": len(ds.tasks),
        "total_videos": n_eps * len(ds.video_keys),
        "total_chunks": (max(ds.episode_indices(), default=0) // CHUNKS_SIZE) + 1,
        "chunks_size": CHUNKS_SIZE,
        "fps": ds.fps,
        "splits": {"train": f"0:{n_eps}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH if ds.video_keys else None,
        "features": _v2_features(ds.features),
    }
    modality = ds.modality or build_modality(ds.features)
    stats = json.loads((ds.root / "meta" / "stats.json").read_text())
    writes = {
        "info.json": json.dumps(info, indent=4),
        "modality.json": json.dumps(modality, indent=4),
        "stats.json": json.dumps(stats, indent=4),
        "tasks.jsonl": "".join(
            json.dumps({"task_index": i, "task": t}) + "\n" for i, t in sorted(ds.tasks.items())
        ),
        "episodes.jsonl": "".join(json.dumps(e) + "\n" for e in episodes_jsonl),
        "episodes_stats.jsonl": "".join(json.dumps(e) + "\n" for e in stats_jsonl),
    }
    for name, text in writes.items():
        (tmp / "meta" / name).write_text(text)
    tmp.rename(out)
    return {
        "episodes": n_eps,
        "frames": n_frames,
        "cameras": ds.video_keys,
        "modality": modality,
        "out": str(out),
    }

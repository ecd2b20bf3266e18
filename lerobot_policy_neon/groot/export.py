"""`neon groot export <v3 dataset> <out>`: GR00T-flavoured LeRobot v2.1, for both GR00T generations.

Writes one parquet and one mp4 per episode (chunks of 1000), meta/info.json (v2.1: video features
keep their `info`, rewritten to describe the files written, with the per-feature fps), tasks.jsonl,
episodes.jsonl, episodes_stats.jsonl and stats.json in v2.1's shape computed over all frames
(groot/stats.py), and meta/modality.json: Neon's groups from the embodiment table, or GR00T's
built-in G1 groups with `--embodiment unitree_g1` (groot/embodiments.py). Tabular values are copied
unchanged (re-ordered by name for unitree_g1); videos are cut per episode and re-encoded (h264 by
default, what GR00T's decoders read). Episodes shorter than the action horizon are reported: GR00T
has no valid timestep in them.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from ..data.layout import DatasetLayout, column_values
from .embodiments import (
    DEFAULT_ACTION_HORIZON,
    EMBODIMENTS,
    FILLED,
    G1_ACTION_GROUPS,
    G1_LANGUAGE_KEY,
    G1_STATE_GROUPS,
    g1_layout,
    modality_config_py,
)
from .modality import LANGUAGE_KEY, build_modality
from .stats import DatasetStats, numeric_columns
from .video import write_episode_video

CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
LANGUAGE_COLUMN = f"annotation.{LANGUAGE_KEY}"


def video_info(path: Path) -> dict:
    """v2.1's `info` of a video feature, read from the file itself."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        return {
            "video.fps": float(stream.average_rate),
            "video.height": stream.codec_context.height,
            "video.width": stream.codec_context.width,
            "video.channels": 3,
            "video.codec": stream.codec_context.name,
            "video.pix_fmt": stream.codec_context.pix_fmt,
            "video.is_depth_map": False,
            "has_audio": len(container.streams.audio) > 0,
        }


def _v2_features(features: dict, written: dict[str, Path], fps: float) -> dict:
    """Video features keep `info` (what GR00T's v3 -> v2 converter writes, and what N1.5 reads when
    the names say "channels"), rewritten from the files written, with the per-feature fps."""
    out = {}
    for key, feat in features.items():
        feat = dict(feat)
        if feat.get("dtype") == "video":
            feat.pop("video_info", None)
            feat["names"] = ["height", "width", "channels"]  # v2.1's names, with which `info` goes
            feat["info"] = video_info(written[key]) if key in written else feat.get("info", {})
            feat["fps"] = fps
        out[key] = feat
    return out


def _to_g1(rows, features: dict) -> tuple:
    """Rows and features in GR00T's G1 layout (state and action re-grouped by joint name)."""
    rows, features, modality = rows.copy(), dict(features), {}
    for key, groups, part in (
        ("observation.state", G1_STATE_GROUPS, "state"),
        ("action", G1_ACTION_GROUPS, "action"),
    ):
        names = list(features[key].get("names") or [])
        values, out_names, slices = g1_layout(names, column_values(rows, key), groups, key)
        rows[key] = list(values.astype(np.float32))
        features[key] = {**features[key], "dtype": "float32", "shape": [len(out_names)], "names": out_names}
        modality[part] = slices
    for spec in modality["action"].values():
        spec["absolute"] = True
    return rows, features, modality


def export_groot(
    src: str | Path,
    out: str | Path,
    vcodec: str = "h264",
    progress: bool = True,
    embodiment: str = "new_embodiment",
    action_horizon: int | None = None,
) -> dict:
    if embodiment not in EMBODIMENTS:
        raise ValueError(f"embodiment={embodiment!r}; expected one of {list(EMBODIMENTS)}")
    horizon = action_horizon or DEFAULT_ACTION_HORIZON[embodiment]
    ds = DatasetLayout(src)
    if ds.version != "v3":
        raise ValueError(f"{src} is a {ds.version} dataset; `neon groot export` reads LeRobot v3")
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new folder (nothing is overwritten)")
    language = f"annotation.{G1_LANGUAGE_KEY}" if embodiment == "unitree_g1" else LANGUAGE_COLUMN
    source_features = {k: v for k, v in ds.features.items() if k != LANGUAGE_COLUMN}
    source_features[language] = ds.features.get(
        LANGUAGE_COLUMN, {"dtype": "int64", "shape": [1], "names": None}
    )
    features = source_features
    g1_modality = None
    if embodiment == "unitree_g1":
        missing = [k for k in ("observation.state", "action") if k not in features]
        if missing or "observation.images.ego_view" not in features:
            raise ValueError(
                f"--embodiment unitree_g1 needs observation.state, action and the ego_view camera "
                f"(GR00T's G1 video key); {src} lacks {missing or ['observation.images.ego_view']}"
            )
    tmp = out.with_name(f".{out.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "meta").mkdir(parents=True)
    episodes_jsonl, stats_jsonl, written, short = [], [], {}, []
    stats = DatasetStats(numeric_columns(features))
    for ep in tqdm(ds.episode_indices(), desc="exporting episodes", disable=not progress, unit="episode"):
        meta, rows = ds.episode_meta(ep), ds.episode_rows(ep)
        rows[language] = rows.pop(LANGUAGE_COLUMN) if LANGUAGE_COLUMN in rows.columns else rows["task_index"]
        if embodiment == "unitree_g1":
            rows, features, g1_modality = _to_g1(rows, source_features)
        chunk = ep // CHUNKS_SIZE
        path = tmp / DATA_PATH.format(episode_chunk=chunk, episode_index=ep)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.Table.from_pandas(rows, preserve_index=False), path)
        for key in ds.video_keys:
            dst = tmp / VIDEO_PATH.format(episode_chunk=chunk, video_key=key, episode_index=ep)
            count = write_episode_video(ds.video(ep, key), ds.fps, dst, vcodec)
            if count != len(rows):
                raise ValueError(f"episode {ep} {key}: {count} video frames for {len(rows)} rows")
            written.setdefault(key, dst)
        episodes_jsonl.append(
            {"episode_index": ep, "tasks": list(meta["tasks"]), "length": int(meta["length"])}
        )
        stats_jsonl.append({"episode_index": ep, "stats": stats.episode(rows)})
        if len(rows) < horizon:
            short.append({"episode_index": ep, "length": len(rows)})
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
        "features": _v2_features(features, written, ds.fps),
    }
    if g1_modality is not None:
        modality = {
            **g1_modality,
            "video": {"ego_view": {"original_key": "observation.images.ego_view"}},
            "annotation": {G1_LANGUAGE_KEY: {}},
        }
    else:
        modality = ds.modality or build_modality(ds.features)
    export_note = {
        "source": str(ds.root),
        "embodiment": embodiment,
        "action_horizon": horizon,
        "episodes_shorter_than_horizon": short,
        "filled": dict(FILLED) if embodiment == "unitree_g1" else {},
    }
    writes = {
        "info.json": json.dumps(info, indent=4),
        "modality.json": json.dumps(modality, indent=4),
        "stats.json": json.dumps(stats.dataset(), indent=4),
        "tasks.jsonl": "".join(
            json.dumps({"task_index": i, "task": t}) + "\n" for i, t in sorted(ds.tasks.items())
        ),
        "episodes.jsonl": "".join(json.dumps(e) + "\n" for e in episodes_jsonl),
        "episodes_stats.jsonl": "".join(json.dumps(e) + "\n" for e in stats_jsonl),
        "neon_export.json": json.dumps(export_note, indent=4),
    }
    if embodiment == "new_embodiment":
        writes["gr00t_modality_config.py"] = modality_config_py(modality, language, horizon)
    for name, text in writes.items():
        (tmp / "meta" / name).write_text(text)
    tmp.rename(out)
    return {
        "episodes": n_eps,
        "frames": n_frames,
        "cameras": ds.video_keys,
        "embodiment": embodiment,
        "modality": modality,
        "episodes_shorter_than_horizon": short,
        "out": str(out),
    }

"""`neon groot import <GR00T v2 dataset> <out>`: LeRobot v3, keeping GR00T's modality names.

The dataset is first normalised into a LeRobot v2.1 staging copy (parquet rewritten, videos linked,
never modified in place), then LeRobot's own v2.1 -> v3.0 converter functions build the v3 layout
(videos are concatenated by stream copy: no frame is re-encoded). On the way:
- per-dimension names become `<modality group>.<i>` (GR00T's `motor_0..` names say nothing),
- cameras are named by their modality.json video key (`observation.images.<key>`),
- video features listed in info.json without any video file are dropped (reported),
- timestamps are re-based to frame_index / fps when the source starts late (reported),
- `frame_index` is added when missing, per-episode stats are computed (v2.0 has none),
- meta/modality.json is kept, so `neon groot export` writes the same layout back.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from ..data.layout import DatasetLayout, decode_span
from .modality import names_from_slices

STATS_FRAMES = 60  # frames per episode and camera sampled for image statistics


def _video_renames(ds: DatasetLayout) -> dict[str, str]:
    """original video key -> v3 key, following modality.json's video section."""
    renames = {}
    for new, spec in (ds.modality or {}).get("video", {}).items():
        renames[spec.get("original_key", f"observation.images.{new}")] = f"observation.images.{new}"
    return renames


def _image_stats(frames: list[np.ndarray]) -> dict:
    from lerobot.datasets.compute_stats import get_feature_stats

    arr = np.stack(frames).transpose(0, 3, 1, 2).astype(np.float64)  # N, C, H, W
    stats = get_feature_stats(arr, axis=(0, 2, 3), keepdims=True)
    return {k: (v if k == "count" else np.squeeze(v / 255.0, axis=0)).tolist() for k, v in stats.items()}


def _vector_stats(values: np.ndarray) -> dict:
    from lerobot.datasets.compute_stats import get_feature_stats

    return {
        k: np.asarray(v).tolist()
        for k, v in get_feature_stats(values, axis=0, keepdims=values.ndim == 1).items()
    }


def import_groot(src: str | Path, out: str | Path, progress: bool = True) -> dict:
    from lerobot.scripts import convert_dataset_v21_to_v30 as v21_to_v30

    ds = DatasetLayout(src)
    if ds.version != "v2":
        raise ValueError(f"{src} is a {ds.version} dataset; `neon groot import` reads GR00T LeRobot v2.x")
    if ds.modality is None:
        raise FileNotFoundError(f"{ds.root}/meta/modality.json missing: it names the state/action groups")
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new folder (nothing is overwritten)")
    stage = out.with_name(f".{out.name}.staging")
    built = out.with_name(f".{out.name}.partial")
    for d in (stage, built):
        shutil.rmtree(d, ignore_errors=True)
    (stage / "meta").mkdir(parents=True)
    eps = ds.episode_indices()
    renames = _video_renames(ds)
    dropped, kept_videos = [], {}
    for key in ds.video_keys:
        if all(ds.video(ep, key).path.is_file() for ep in eps):
            kept_videos[key] = renames.get(key, key)
        else:
            dropped.append(key)

    features: dict = {}
    for key, feat in ds.features.items():
        if feat.get("dtype") == "video":
            if key not in kept_videos:
                continue
            feat = dict(feat)
            feat["info"] = feat.pop("video_info", feat.get("info", {}))
            features[kept_videos[key]] = feat
            continue
        feat = dict(feat)
        part = {"observation.state": "state", "action": "action"}.get(key)
        if part and part in ds.modality:
            groups = {g: s for g, s in ds.modality[part].items() if s.get("original_key", key) == key}
            original = feat.get("names")
            feat["names"] = names_from_slices(groups, int(feat["shape"][0]), original)
        features[key] = feat
    features.setdefault("frame_index", {"dtype": "int64", "shape": [1], "names": None})

    rebased, stats_lines = [], []
    chunks = int(ds.info.get("chunks_size", 1000))
    for ep in tqdm(eps, desc="staging episodes", disable=not progress, unit="episode"):
        rows = ds.episode_rows(ep)
        n = len(rows)
        rows["frame_index"] = np.arange(n, dtype=np.int64)
        expected = rows["frame_index"].to_numpy() / ds.fps
        ts = rows["timestamp"].to_numpy(dtype=np.float64)
        if np.abs(ts - expected).max() > 1e-4:
            rebased.append({"episode": ep, "first_timestamp_s": float(ts[0])})
            rows["timestamp"] = expected.astype(rows["timestamp"].dtype)
        path = stage / f"data/chunk-{ep // chunks:03d}/episode_{ep:06d}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.Table.from_pandas(rows, preserve_index=False), path)
        ep_stats = {}
        for key, feat in features.items():
            if feat["dtype"] == "video" or key not in rows.columns:
                continue
            ep_stats[key] = _vector_stats(
                np.stack([np.asarray(v, dtype=np.float64).reshape(-1) for v in rows[key]])
            )
        for old, new in kept_videos.items():
            video = ds.video(ep, old)
            link = stage / f"videos/chunk-{ep // chunks:03d}/{new}/episode_{ep:06d}.mp4"
            link.parent.mkdir(parents=True, exist_ok=True)
            link.symlink_to(video.path.resolve())
            frames = list(decode_span(video, ds.fps))
            if len(frames) != n:
                raise ValueError(f"episode {ep} {old}: {len(frames)} video frames for {n} rows")
            pick = np.linspace(0, n - 1, min(STATS_FRAMES, n)).round().astype(int)
            ep_stats[new] = _image_stats([frames[i] for i in pick])
        stats_lines.append({"episode_index": ep, "stats": ep_stats})

    info = dict(ds.info)
    info.update(
        codebase_version="v2.1",
        features=features,
        total_videos=len(eps) * len(kept_videos),
        total_chunks=max(eps) // chunks + 1,
        fps=ds.fps,
        splits={"train": f"0:{len(eps)}"},  # the episodes present (GR00T's sample says 0:100 for 5)
    )
    (stage / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    for name in ("tasks.jsonl", "episodes.jsonl"):
        shutil.copy(ds.root / "meta" / name, stage / "meta" / name)
    (stage / "meta" / "episodes_stats.jsonl").write_text("".join(json.dumps(s) + "\n" for s in stats_lines))

    v21_to_v30.convert_info(stage, built, 100, 500)
    v21_to_v30.convert_tasks(stage, built)
    episodes_meta = v21_to_v30.convert_data(stage, built, 100)
    video_meta = v21_to_v30.convert_videos(stage, built, 500)
    v21_to_v30.convert_episodes_metadata(stage, built, episodes_meta, video_meta)

    modality = json.loads(json.dumps(ds.modality))
    modality["video"] = {
        k.removeprefix("observation.images."): {"original_key": k} for k in kept_videos.values()
    }
    (built / "meta" / "modality.json").write_text(json.dumps(modality, indent=4))
    report = {
        "source": str(ds.root),
        "episodes": len(eps),
        "frames": int(sum(int(e["length"]) for e in ds.episodes)),
        "cameras": list(kept_videos.values()),
        "dropped_video_features": dropped,
        "timestamps_rebased": rebased,
        "state_names": features["observation.state"]["names"],
        "action_names": features["action"]["names"],
    }
    (built / "meta" / "neon_import.json").write_text(json.dumps(report, indent=2))
    shutil.rmtree(stage)
    built.rename(out)
    return report

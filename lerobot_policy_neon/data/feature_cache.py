"""Frozen-backbone feature cache: run the backbone once per dataset, train the decoder from disk.

Layout of a cache directory:
    cache.json                 identity (everything that changes the features) + layout
    shard-00000.safetensors    fp16 features of `shard_size` consecutive dataset frames
    text.safetensors           instruction states per task string, word pieces or one pooled
                               vector (per-frame families), with the phrasings training may swap in
    dataset/                   the dataset's metadata and tables without its videos: a LeRobot v3
                               dataset `lerobot-train --dataset.root=<cache>/dataset` loads without
                               decoding a single video frame

Per-frame families (the CNN) store one feature map per frame and assemble each window at lookup
time (the window is 4 frames, so this is 4x smaller than storing windows, and exact). Per-window
families (video language models, whose tokens depend on the whole clip and the instruction) store
the backbone's token sequence for the window ending at every frame, padded per shard, with a mask.

Shards are written to a temporary name and renamed when complete, so an interrupted build resumes
with the shards it has and never reads a torn one. Shard k belongs to rank k % world_size, so
`accelerate launch` builds a cache identical to a single-process build.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors import safe_open
from safetensors.torch import save_file
from tqdm import tqdm

from ..model.backbones.base import resize_frames
from .augment import augment
from .episode_frames import decodes_by_episode, frames_in_order

FORMAT_VERSION = 2  # 2: the text store holds per-token states
CACHE_FILE = "cache.json"
STORE_DTYPES = {"float16": torch.float16, "bfloat16": torch.bfloat16, "float32": torch.float32}


class StaleCacheError(ValueError):
    """The cache on disk was built for a different dataset, backbone or window."""


def dataset_fingerprint(root: str | Path) -> str:
    """Content hash of a LeRobot v3 dataset: its metadata bytes plus every data/video file's size."""
    root = Path(root)
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if not p.is_file():
            continue
        rel = p.relative_to(root).as_posix()
        h.update(rel.encode())
        if rel.startswith("meta/"):
            h.update(p.read_bytes())
        else:
            h.update(str(p.stat().st_size).encode())
    return h.hexdigest()[:16]


def _frame_items(ds, cameras: list[str], lo: int, hi: int, by_episode: bool):
    """(episode index, {camera: frame or window}, task) per dataset frame lo..hi-1. `by_episode`:
    per-frame caches read each episode's frames in one decode (data/episode_frames.py); the task is
    then not read (per-frame features do not depend on it)."""
    if by_episode:
        for _, episode, frames in frames_in_order(ds, cameras, lo, hi):
            yield episode, frames, None
        return
    for i in range(lo, hi):
        item = ds[i]
        yield int(item["episode_index"]), {c: item[c] for c in cameras}, item["task"]


def _batches(ds, cfg, lo: int, hi: int, batch_size: int, by_episode: bool):
    """(frames (B, [T,] V, C, H, W) resized, episode indices, tasks) for dataset frames lo..hi-1."""
    items = _frame_items(ds, cfg.cameras, lo, hi, by_episode)
    for start in range(lo, hi, batch_size):
        got = [next(items) for _ in range(min(batch_size, hi - start))]
        frames = torch.stack(
            [
                torch.stack([resize_frames(f[c], cfg.image_size) for c in cfg.cameras], dim=-4)
                for _, f, _ in got
            ]
        )
        yield frames, [e for e, _, _ in got], [t for _, _, t in got]


def cache_identity(
    cfg, backbone, repo_id: str, root: str | Path, store_dtype: str, augment_views: int = 0
) -> dict:
    return {
        "augment_views": augment_views,
        "format": FORMAT_VERSION,
        "dataset": {"repo_id": repo_id, "fingerprint": dataset_fingerprint(root)},
        "backbone": backbone.identity(),
        "image_size": cfg.image_size,
        "cameras": list(cfg.cameras),
        # a per-frame cache holds frames, so any window is assembled from it at lookup time
        "n_obs_frames": None if backbone.per_frame else cfg.n_obs_frames,
        "frame_stride": None if backbone.per_frame else cfg.frame_stride,
        "store_dtype": store_dtype,
    }


def _diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _diff(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k}: cache has {va!r}, now {vb!r}")
    return out


@dataclass
class CacheLayout:
    per_frame: bool
    num_frames: int
    shard_size: int
    episodes: list[tuple[int, int]]  # (dataset_from_index, dataset_to_index) per episode
    views: int = 1  # 1 + the number of augmented views stored per frame

    @property
    def num_shards(self) -> int:
        return (self.num_frames + self.shard_size - 1) // self.shard_size


def _shard_path(cache: Path, k: int) -> Path:
    return cache / f"shard-{k:05d}.safetensors"


def _window_indices(index: torch.Tensor, deltas: list[int], bounds: torch.Tensor) -> torch.Tensor:
    """Frame indices of each window, clamped to its episode (as LeRobot pads windows)."""
    lo, hi = bounds[:, 0:1], bounds[:, 1:2] - 1
    return torch.clamp(index[:, None] + torch.tensor(deltas)[None], lo, hi)


def _episode_bounds(index: torch.Tensor, episodes: list[tuple[int, int]]) -> torch.Tensor:
    starts = torch.tensor([s for s, _ in episodes])
    ends = torch.tensor([e for _, e in episodes])
    ep = torch.searchsorted(starts, index, right=True) - 1
    return torch.stack([starts[ep], ends[ep]], dim=1)


# ------------------------------------------------------------------------------------------ build
def fill_features(policy_cfg, meta) -> None:
    """As make_policy does: inputs/outputs from the dataset when the config does not name them."""
    from lerobot.configs.types import FeatureType
    from lerobot.utils.feature_utils import dataset_to_policy_features

    feats = dataset_to_policy_features(meta.features)
    if not policy_cfg.output_features:
        policy_cfg.output_features = {k: f for k, f in feats.items() if f.type is FeatureType.ACTION}
    if not policy_cfg.input_features:
        policy_cfg.input_features = {k: f for k, f in feats.items() if k not in policy_cfg.output_features}


def build_feature_cache(
    policy_cfg,
    repo_id: str,
    root: str | Path,
    out: str | Path,
    *,
    batch_size: int = 16,
    shard_size: int = 256,
    store_dtype: str = "float16",
    rank: int = 0,
    world_size: int = 1,
    device: str = "cpu",
    progress: bool = True,
    augment_views: int = 0,
) -> Path:
    """Compute (or finish computing) the cache; returns its directory. Refuses a stale cache.
    Instructions are encoded for the dataset's tasks and every phrasing training may swap in for
    them (data/phrasings.py)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from ..model.backbones import build_backbone

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    backbone = build_backbone(policy_cfg).to(device)
    meta_ds = LeRobotDataset(repo_id, root=root, video_backend="pyav")
    fill_features(policy_cfg, meta_ds.meta)
    if augment_views and not backbone.per_frame:
        raise ValueError(
            f"augment_views={augment_views}: augmented views are cached for per-frame backbones "
            f"(torchvision) only; {backbone.family} tokens depend on the whole clip"
        )
    ident = cache_identity(policy_cfg, backbone, repo_id, root, store_dtype, augment_views)
    existing = out / CACHE_FILE
    if existing.is_file():
        old = json.loads(existing.read_text())["identity"]
        if old != ident:
            raise StaleCacheError(
                f"{out} holds a cache for another set-up; delete it or choose another "
                f"--output: " + "; ".join(_diff(old, ident))
            )
    missing = [c for c in policy_cfg.cameras if c not in meta_ds.meta.video_keys + meta_ds.meta.image_keys]
    if missing:
        raise KeyError(f"dataset {repo_id} has no camera {missing}; it has {meta_ds.meta.camera_keys}")
    eps = meta_ds.meta.episodes
    layout = CacheLayout(
        per_frame=backbone.per_frame,
        num_frames=meta_ds.num_frames,
        shard_size=shard_size,
        episodes=[
            (int(a), int(b)) for a, b in zip(eps["dataset_from_index"], eps["dataset_to_index"], strict=True)
        ],
        views=1 + augment_views,
    )
    if backbone.per_frame:
        ds = meta_ds
    else:
        fps = meta_ds.fps
        delta = {c: [i / fps for i in policy_cfg.observation_delta_indices] for c in policy_cfg.cameras}
        ds = LeRobotDataset(repo_id, root=root, delta_timestamps=delta, video_backend="pyav")
    dtype = STORE_DTYPES[store_dtype]
    by_episode = backbone.per_frame and decodes_by_episode(ds, policy_cfg.cameras)
    mine = [
        k for k in range(layout.num_shards) if k % world_size == rank and not _shard_path(out, k).is_file()
    ]
    bar = tqdm(
        total=sum(min(shard_size, layout.num_frames - k * shard_size) for k in mine),
        desc=f"caching features (rank {rank})",
        disable=not progress,
        unit="frame",
    )
    for k in mine:
        lo, hi = k * shard_size, min((k + 1) * shard_size, layout.num_frames)
        feats, masks = [], []
        for frames, eps, tasks in _batches(ds, policy_cfg, lo, hi, batch_size, by_episode):
            frames = frames.to(device)
            with torch.no_grad():
                if backbone.per_frame and augment_views:  # (B, 1 + K, V, n, C); view 0 = the frame itself
                    views = [frames] + [
                        torch.stack([augment(f, e, v) for f, e in zip(frames, eps, strict=True)])
                        for v in range(1, augment_views + 1)
                    ]
                    feats.append(torch.stack([backbone.encode_frames(x) for x in views], 1).to(dtype).cpu())
                elif backbone.per_frame:  # (B, V, C, H, W) -> (B, V, n, C)
                    feats.append(backbone.encode_frames(frames).to(dtype).cpu())
                else:  # (B, T, V, C, H, W) -> tokens (B, N, D)
                    tokens, mask = backbone(frames, tasks)
                    feats.append(tokens.to(dtype).cpu())
                    masks.append(mask.cpu())
            bar.update(len(eps))
        tensors = {"index": torch.arange(lo, hi)}
        if backbone.per_frame:
            tensors["features"] = torch.cat(feats)
        else:
            n = max(f.shape[1] for f in feats)
            tensors["features"] = torch.cat(
                [torch.nn.functional.pad(f, (0, 0, 0, n - f.shape[1])) for f in feats]
            )
            tensors["mask"] = torch.cat([torch.nn.functional.pad(m, (0, n - m.shape[1])) for m in masks])
        tmp = out / f".shard-{k:05d}.tmp"
        save_file(tensors, str(tmp))
        os.replace(tmp, _shard_path(out, k))
    bar.close()
    if world_size > 1 and torch.distributed.is_initialized():
        torch.distributed.barrier()  # every rank's shards are on disk before rank 0 seals the cache
    if rank == 0:
        if backbone.per_frame and not (out / "text.safetensors").is_file():
            from .phrasings import phrasing_groups

            swaps = {p for group in phrasing_groups(root).values() for p in group}
            tasks = sorted(set(meta_ds.meta.tasks.index.tolist()) | swaps)
            with torch.no_grad():
                states, mask = backbone.embed_text(tasks)
            _atomic_save(
                {"states": states.to(dtype).cpu(), "lengths": mask.sum(1).cpu()},
                out / "text.safetensors",
                {"tasks": json.dumps(tasks)},
            )
        _write_videoless_dataset(Path(root), out / "dataset", policy_cfg.cameras)
    if rank == 0 and all(_shard_path(out, k).is_file() for k in range(layout.num_shards)):
        cams = {c: list(meta_ds.meta.features[c]["shape"]) for c in policy_cfg.cameras}
        _atomic_write(
            out / CACHE_FILE,
            json.dumps(
                {
                    "identity": ident,
                    "layout": layout.__dict__,
                    "camera_shapes": cams,
                    "hidden_size": backbone.hidden_size,
                },
                indent=2,
                sort_keys=True,
            ),
        )
    return out


def _atomic_save(tensors: dict, path: Path, metadata: dict | None = None) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    save_file(tensors, str(tmp), metadata=metadata)
    os.replace(tmp, path)


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _write_videoless_dataset(src: Path, dst: Path, cameras: list[str]) -> None:
    """Copy the dataset's meta/ and data/ with the cached cameras removed from its features."""
    if (dst / "meta" / "info.json").is_file():
        return
    tmp = dst.with_name(f".{dst.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src / "meta", tmp / "meta")
    shutil.copytree(src / "data", tmp / "data")
    info = json.loads((tmp / "meta" / "info.json").read_text())
    for c in cameras:
        info["features"].pop(c, None)
    (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    os.replace(tmp, dst)


# ------------------------------------------------------------------------------------------ read
def _read_outside_autocast(read):
    """Stored rows are read as they are, also under `--policy.use_amp` (CPU autocast's bfloat16
    refuses to concatenate the float16 rows); the policy's layers autocast what they compute from
    them. A fresh context per call: one shared autocast object, entered again by a nested read
    (`lookup` -> `lookup_split`), would leave autocast off after it."""

    @functools.wraps(read)
    def outside(*args, **kwargs):
        with torch.autocast(device_type="cpu", enabled=False):
            return read(*args, **kwargs)

    return outside


class FeatureCache:
    """Reads cached backbone outputs for a batch's dataset frame indices (memory-mapped shards)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        meta_file = self.path / CACHE_FILE
        if not meta_file.is_file():
            raise FileNotFoundError(
                f"{self.path} is not a complete Neon feature cache (no {CACHE_FILE}); "
                f"build it with `neon cache-features` (it resumes where it stopped)"
            )
        meta = json.loads(meta_file.read_text())
        self.identity, self.camera_shapes = meta["identity"], meta["camera_shapes"]
        self.hidden_size = int(meta["hidden_size"])
        self.layout = CacheLayout(
            **{**meta["layout"], "episodes": [tuple(e) for e in meta["layout"]["episodes"]]}
        )
        self._shards: dict[int, object] = {}
        self._text: dict[str, torch.Tensor] | None = None

    def check(self, cfg) -> None:
        """Refuse a cache built for another backbone, layer, image size or camera set, or (per-window
        caches) another window."""
        want = {
            "backbone_id": cfg.backbone,
            "select_layer": cfg.select_layer,
            "image_size": cfg.image_size,
            "text_encoder": cfg.text_encoder if cfg.backbone.startswith("torchvision:") else None,
            "token_pool": cfg.token_pool if self.layout.per_frame else None,
            "text_tokens": cfg.text_tokens if self.layout.per_frame else None,
            "cameras": list(cfg.cameras),
            "n_obs_frames": cfg.n_obs_frames,
            "frame_stride": cfg.frame_stride,
        }
        bb = self.identity["backbone"]
        have = {
            "backbone_id": bb["id"],
            "select_layer": bb.get("select_layer", cfg.select_layer),
            "text_encoder": bb.get("text_encoder") if cfg.backbone.startswith("torchvision:") else None,
            "token_pool": bb.get("token_pool", 1) if self.layout.per_frame else None,
            "text_tokens": bb.get("text_tokens", False) if self.layout.per_frame else None,
            "image_size": self.identity["image_size"],
            "cameras": self.identity["cameras"],
            "n_obs_frames": self.identity["n_obs_frames"],
            "frame_stride": self.identity["frame_stride"],
        }
        if self.layout.per_frame:  # frames, not windows: any window is assembled at lookup time
            for key in ("n_obs_frames", "frame_stride"):
                have.pop(key)
                want.pop(key)
        if cfg.select_layer is None:
            have.pop("select_layer")
            want.pop("select_layer")
        problems = _diff(have, want)
        if problems:
            raise StaleCacheError(
                f"feature cache {self.path} does not match this policy: " + "; ".join(problems)
            )

    def check_dataset(self, root: str | Path) -> None:
        fp = dataset_fingerprint(root)
        if fp != self.identity["dataset"]["fingerprint"]:
            raise StaleCacheError(
                f"feature cache {self.path} was built from another version of the dataset "
                f"(fingerprint {self.identity['dataset']['fingerprint']}, now {fp}); rebuild it"
            )

    def _shard(self, k: int):
        if k not in self._shards:
            self._shards[k] = safe_open(str(_shard_path(self.path, k)), "pt")
        return self._shards[k]

    def _rows(self, index: torch.Tensor, name: str) -> torch.Tensor:
        s = self.layout.shard_size
        out = []
        for i in index.tolist():
            k = i // s
            out.append(self._shard(k).get_slice(name)[i - k * s : i - k * s + 1])
        return out

    def text_states(self, tasks: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """Instruction states (B, L, C) and mask (B, L) as the backbone's `embed_text` gives them."""
        from ..model.backbones.sentence_encoder import pad_tokens

        missing = [t for t in tasks if t not in self.texts()]
        if missing:
            raise KeyError(
                f"instruction(s) {missing} are not in feature cache {self.path}; it holds the dataset's "
                f"tasks and the phrasings given when it was built"
            )
        return pad_tokens([self.texts()[t] for t in tasks])

    def texts(self) -> dict[str, torch.Tensor]:
        """Every instruction the cache holds, with its (L, C) states."""
        if self._text is None:
            with safe_open(str(self.path / "text.safetensors"), "pt") as f:
                names = json.loads(f.metadata()["tasks"])
                states, lengths = f.get_tensor("states"), f.get_tensor("lengths")
            self._text = {n: states[i, : int(lengths[i])] for i, n in enumerate(names)}
        return self._text

    def random_views(self, n: int) -> torch.Tensor | None:
        """One stored view per sample (0 is the unaugmented frame), for training; None if none stored."""
        return torch.randint(0, self.layout.views, (n,)) if self.layout.views > 1 else None

    @_read_outside_autocast
    def lookup(
        self, index: torch.Tensor, tasks: list[str], deltas: list[int], views: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Backbone tokens and mask for the windows ending at dataset frames `index` (B,); `views`
        picks a stored augmented view per sample (default: view 0, the frames themselves)."""
        if self.layout.per_frame:
            img, img_mask, txt, txt_mask = self.lookup_split(index, tasks, deltas, views)
            return torch.cat([img, txt], dim=1), torch.cat([img_mask, txt_mask], dim=1)
        index = index.reshape(-1).long().cpu()
        feats, masks = self._rows(index, "features"), self._rows(index, "mask")
        n = max(f.shape[1] for f in feats)
        tokens = torch.cat([torch.nn.functional.pad(f, (0, 0, 0, n - f.shape[1])) for f in feats]).float()
        mask = torch.cat([torch.nn.functional.pad(m, (0, n - m.shape[1])) for m in masks])
        return tokens, mask

    @_read_outside_autocast
    def lookup_split(
        self, index: torch.Tensor, tasks: list[str], deltas: list[int], views: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-frame caches: image tokens, mask, instruction tokens, mask (as `encode_split`)."""
        from ..model.backbones.torchvision_cnn import TorchvisionBackbone

        states, mask = self.text_states(tasks)
        return TorchvisionBackbone.assemble(self.window_features(index, deltas, views), states.float(), mask)

    @_read_outside_autocast
    def window_features(
        self, index: torch.Tensor, deltas: list[int], views: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Per-frame caches: the stored features (B, T, V, n, C_img) of the windows ending at dataset
        frames `index` (B,), each frame clamped to its episode; `views` as in `lookup`."""
        index = index.reshape(-1).long().cpu()
        win = _window_indices(index, deltas, _episode_bounds(index, self.layout.episodes))  # (B, T)
        rows = torch.cat(self._rows(win.reshape(-1), "features"))  # (B*T, [views,] V, n, C)
        if self.layout.views > 1:
            pick = torch.zeros(len(index), dtype=torch.long) if views is None else views.long()
            rows = rows[torch.arange(rows.shape[0]), pick.repeat_interleave(win.shape[1])]
        return rows.reshape(*win.shape, *rows.shape[1:]).float()

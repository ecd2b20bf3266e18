"""Inverse dynamics model (DreamGen style): action chunks from two frames, t and t+k.

    neon synth idm train --dataset <seed v3 dataset> --out <idm dir> [--gap 8] [--steps 2000]
    neon synth idm label --idm <idm dir> --input <v3 dataset | folder of mp4 + txt> --out <dataset>

A frozen ImageNet CNN (the CPU preset's trunk, MobileNetV2) encodes each frame once; a small MLP
maps (features_t, features_t+k, states_t and _t+k when present) to the k actions a_t..a_t+k-1 as
deltas from a base: the states interpolated from t to t+k when they are recorded, else the state of
frame t that a second head estimates from the image (inputs without proprioception, e.g.
world-model videos).
State is dropped at random during training so the model works without it. Labelling predicts a
chunk at every step and averages the overlapping predictions per step. Actions in an input dataset
are ignored (withheld): only frames, instructions and (optionally) state are read.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torchvision
from safetensors.torch import load_file, save_file
from torch import nn
from tqdm import tqdm

from ..data.layout import DatasetLayout, decode_span
from ..g1.embodiment import body_group
from ..model.backbones.torchvision_cnn import ARCHS

REDUCED = 32  # channels per spatial cell after the 1x1 reduction


@dataclass
class IDMConfig:
    action_names: list[str]
    state_names: list[str]
    fps: float
    gap: int = 4  # k: frames t and t+k, chunk a_t..a_t+k-1 (0.4 s at the sim's 10 fps)
    image_size: int = 224  # the CNN's input (frames are resized to it)
    frame_size: int = 128  # the seed dataset's frames: what labelled clips are written at
    arch: str = "mobilenet_v2"
    pretrained: bool = True
    hidden: int = 512
    state_dropout: float = 0.3
    stats: dict | None = None  # mean/std of actions and states (normalised targets)


class FrameEncoder(nn.Module):
    """Frozen CNN trunk -> (C, h, w) feature map per frame, computed once per dataset."""

    def __init__(self, arch: str, pretrained: bool):
        super().__init__()
        ctor, weights, self.channels, trunk = ARCHS[arch]
        self.trunk = trunk(getattr(torchvision.models, ctor)(weights=weights if pretrained else None)).eval()
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        self.requires_grad_(False)

    @torch.no_grad()
    def forward(self, frames_uint8: np.ndarray, size: int, batch: int = 64) -> torch.Tensor:
        out = []
        for i in range(0, len(frames_uint8), batch):
            x = torch.from_numpy(frames_uint8[i : i + batch]).permute(0, 3, 1, 2).float() / 255.0
            if x.shape[-1] != size or x.shape[-2] != size:
                x = nn.functional.interpolate(x, size=(size, size), mode="bilinear", antialias=True)
            out.append(self.trunk((x - self.mean) / self.std))
        return torch.cat(out)


class InverseDynamicsModel(nn.Module):
    def __init__(self, cfg: IDMConfig, channels: int, cells: int):
        super().__init__()
        self.cfg = cfg
        a, s = len(cfg.action_names), len(cfg.state_names)
        self.reduce = nn.Conv2d(channels, REDUCED, 1)
        f = REDUCED * cells
        self.net = nn.Sequential(
            nn.Linear(3 * f + 2 * s + 1, cfg.hidden),
            nn.GELU(),
            nn.Linear(cfg.hidden, cfg.hidden),
            nn.GELU(),
            nn.Linear(cfg.hidden, cfg.gap * a),
        )
        nn.init.zeros_(self.net[-1].weight)  # start from the base (interpolated or held state)
        nn.init.zeros_(self.net[-1].bias)
        self.state_head = nn.Sequential(nn.Linear(f, cfg.hidden), nn.GELU(), nn.Linear(cfg.hidden, max(s, 1)))

    def encode(self, fmap: torch.Tensor) -> torch.Tensor:
        return self.reduce(fmap).flatten(1)

    def forward(self, f_t, f_tk, state=None, has_state=None):
        """f_*: (B, C, h, w) maps; state: (B, 2, S) normalised states of frames t and t+k, or None;
        has_state: (B, 1) 0/1 per row (default: all 1 when states are given). Returns normalised
        (B, k, A) action deltas and the (B, S) state of frame t."""
        e_t, e_tk = self.encode(f_t), self.encode(f_tk)
        b = e_t.shape[0]
        if state is None:
            state, has_state = e_t.new_zeros(b, 2, len(self.cfg.state_names)), e_t.new_zeros(b, 1)
        elif has_state is None:
            has_state = e_t.new_ones(b, 1)
        x = torch.cat([e_t, e_tk, e_tk - e_t, state.flatten(1) * has_state, has_state], dim=-1)
        return self.net(x).view(b, self.cfg.gap, -1), self.state_head(e_t)


def _names(feature: dict) -> list[str]:
    names = feature.get("names")
    return list(names.values())[0] if isinstance(names, dict) else list(names)


def _episode_frames(layout: DatasetLayout, ep: int, camera: str) -> np.ndarray:
    return np.stack(list(decode_span(layout.video(ep, camera), layout.fps)))


def _pairs(length: int, gap: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per start t: index of frame t+k (clamped) and the chunk's step indices (clamped)."""
    t = np.arange(length)
    return t, np.minimum(t + gap, length - 1), np.minimum(t[:, None] + np.arange(gap)[None], length - 1)


@dataclass
class _Episode:
    feats: torch.Tensor  # (T, C, h, w)
    actions: np.ndarray | None
    states: np.ndarray | None
    task: str


def _load_episodes(layout: DatasetLayout, encoder: FrameEncoder, cfg: IDMConfig, camera: str, progress: bool):
    eps = []
    for ep in tqdm(layout.episode_indices(), desc="encoding frames", disable=not progress, unit="episode"):
        rows = layout.episode_rows(ep)
        feats = encoder(_episode_frames(layout, ep, camera), cfg.image_size)
        acts = np.stack(rows["action"].to_numpy()).astype(np.float32) if "action" in rows else None
        states = (
            np.stack(rows["observation.state"].to_numpy()).astype(np.float32)
            if "observation.state" in rows
            else None
        )
        task = layout.tasks[int(rows["task_index"].iloc[0])]
        eps.append(_Episode(feats, acts, states, task))
    return eps


def train_idm(
    dataset: str | Path,
    out: str | Path,
    gap: int = 4,
    steps: int = 2000,
    batch: int = 64,
    lr: float = 1e-3,
    pretrained: bool = True,
    camera: str = "observation.images.ego_view",
    progress: bool = True,
    seed: int = 0,
    image_size: int = 224,
) -> dict:
    """`image_size`: frames are resized to it before the CNN; 224 (from 128 px recordings) gives the
    CNN a 7x7 rather than a 4x4 map to read the arm's pose from (docs/data.md: the label error)."""
    layout = DatasetLayout(dataset)
    cfg = IDMConfig(
        action_names=_names(layout.features["action"]),
        state_names=_names(layout.features["observation.state"]),
        fps=layout.fps,
        gap=gap,
        pretrained=pretrained,
        image_size=image_size,
        frame_size=int(layout.features[camera]["shape"][0]),
    )
    torch.manual_seed(seed)
    encoder = FrameEncoder(cfg.arch, pretrained)
    eps = _load_episodes(layout, encoder, cfg, camera, progress)
    base_of = _base_map(cfg)
    f_t, f_tk, held, interp, s_pairs = [], [], [], [], []  # per start t, raw (unnormalised) targets
    for e in eps:
        t, tk, steps_idx = _pairs(len(e.actions), gap)
        f_t.append(e.feats[t])
        f_tk.append(e.feats[tk])
        chunk = e.actions[steps_idx]
        held.append(chunk - base_of(e.states[t])[:, None])  # deltas from the state of frame t
        interp.append(chunk - _interpolated_base(base_of(e.states[t]), base_of(e.states[tk]), gap))
        s_pairs.append(e.states[np.stack([t, tk], 1)])
    held, interp, s_pairs = (np.concatenate(x) for x in (held, interp, s_pairs))
    deltas, states = held.reshape(-1, held.shape[-1]), np.concatenate([e.states for e in eps])
    cfg.stats = {
        "action_mean": deltas.mean(0).tolist(),
        "action_std": (deltas.std(0) + 1e-3).tolist(),
        "state_mean": states.mean(0).tolist(),
        "state_std": (states.std(0) + 1e-3).tolist(),
    }
    norm = _Normaliser(cfg)
    chunks, chunks_interp = norm.action(torch.from_numpy(held)), norm.action(torch.from_numpy(interp))
    s_t = norm.state(torch.from_numpy(s_pairs))
    f_t, f_tk = torch.cat(f_t), torch.cat(f_tk)
    _, c, h, w = f_t.shape
    model = InverseDynamicsModel(cfg, c, h * w)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    gen = torch.Generator().manual_seed(seed)
    losses = []
    for _ in tqdm(range(steps), desc="training IDM", disable=not progress):
        idx = torch.randint(len(f_t), (min(batch, len(f_t)),), generator=gen)
        keep = (torch.rand(len(idx), 1, generator=gen) > cfg.state_dropout).float()
        pred_a, pred_s = model(f_t[idx], f_tk[idx], s_t[idx], keep)
        target = torch.where(keep[:, :, None] > 0, chunks_interp[idx], chunks[idx])
        loss = nn.functional.mse_loss(pred_a, target) + nn.functional.mse_loss(pred_s, s_t[idx, 0])
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(loss.item())
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_file(model.state_dict(), out / "idm.safetensors")
    (out / "idm_config.json").write_text(json.dumps({**asdict(cfg), "channels": c, "cells": h * w}, indent=2))
    return {"out": str(out), "pairs": len(f_t), "final_loss": float(np.mean(losses[-50:]))}


def _base_map(cfg: IDMConfig):
    """The state of frame t laid out as actions (0 for action dims without a state): the IDM
    predicts each action as this base + a delta, so "hold still" is its starting point."""
    idx = [cfg.state_names.index(n) if n in cfg.state_names else -1 for n in cfg.action_names]

    def base(states: np.ndarray) -> np.ndarray:
        out = np.zeros((*states.shape[:-1], len(idx)), dtype=np.float32)
        for j, i in enumerate(idx):
            if i >= 0:
                out[..., j] = states[..., i]
        return out

    return base


def _interpolated_base(b_t: np.ndarray, b_tk: np.ndarray, gap: int) -> np.ndarray:
    """(N, k, A): step j of the chunk sits (j+1)/k of the way from the state at t to the one at
    t+k (position control: the target at j is about where the state is one step later)."""
    w = (np.arange(gap, dtype=np.float32)[None, :, None] + 1) / gap
    return (b_t[:, None] * (1 - w) + b_tk[:, None] * w).astype(np.float32)


class _Normaliser:
    def __init__(self, cfg: IDMConfig):
        s = cfg.stats
        self.am, self.asd = torch.tensor(s["action_mean"]), torch.tensor(s["action_std"])
        self.sm, self.ssd = torch.tensor(s["state_mean"]), torch.tensor(s["state_std"])

    def action(self, a):
        return (a - self.am) / self.asd

    def state(self, x):
        return (x - self.sm) / self.ssd

    def action_inv(self, a):
        return a * self.asd + self.am

    def state_inv(self, x):
        return x * self.ssd + self.sm


class IDMLabeler:
    def __init__(self, idm_dir: str | Path):
        raw = json.loads((Path(idm_dir) / "idm_config.json").read_text())
        channels, cells = raw.pop("channels"), raw.pop("cells")
        raw.setdefault("frame_size", raw["image_size"])  # IDMs saved before the two sizes were split
        self.cfg = IDMConfig(**raw)
        self.model = InverseDynamicsModel(self.cfg, channels, cells)
        self.model.load_state_dict(load_file(Path(idm_dir) / "idm.safetensors"))
        self.model.eval()
        self.encoder = FrameEncoder(self.cfg.arch, self.cfg.pretrained)
        self.norm = _Normaliser(self.cfg)

    @torch.no_grad()
    def label(self, frames: np.ndarray, states: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Actions (T, A) averaged over the overlapping chunks, and states (T, S): the given ones,
        or the IDM's estimate when none are given."""
        feats = self.encoder(frames, self.cfg.image_size)
        n = len(frames)
        t, tk, steps_idx = _pairs(n, self.cfg.gap)
        s_in = (
            None
            if states is None
            else self.norm.state(torch.from_numpy(states[np.stack([t, tk], 1)].astype(np.float32)))
        )
        pred_d, pred_s = self.model(feats[t], feats[tk], s_in)
        est_states = self.norm.state_inv(pred_s).numpy().astype(np.float32)
        base_of = _base_map(self.cfg)
        if states is None:  # hold the estimated state of frame t
            base = np.repeat(base_of(est_states[t])[:, None], self.cfg.gap, axis=1)
        else:  # interpolate between the recorded states of frames t and t+k
            base = _interpolated_base(base_of(states[t]), base_of(states[tk]), self.cfg.gap)
        pred_a = self.norm.action_inv(pred_d).numpy() + base
        total = np.zeros((n, pred_a.shape[-1]))
        count = np.zeros((n, 1))
        for i in range(n):
            for j, step in enumerate(steps_idx[i]):
                if i + j < n:  # clamped duplicates past the end are not averaged in
                    total[step] += pred_a[i, j]
                    count[step] += 1
        actions = (total / count).astype(np.float32)
        return actions, (states.astype(np.float32) if states is not None else est_states)


def _write_labelled(out, repo_id, fps, action_names, state_names, image_size, episodes, progress) -> None:
    """episodes: iterable of (frames uint8 (T,H,W,3), states (T,S), actions (T,A), task). Frames are
    stored losslessly (as the sim records them), so labelling does not degrade them."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from ..sim.dataset_features import sim_video_encoder

    features = {
        "observation.images.ego_view": {
            "dtype": "video",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {"dtype": "float32", "shape": (len(state_names),), "names": state_names},
        "action": {"dtype": "float32", "shape": (len(action_names),), "names": action_names},
    }
    ds = LeRobotDataset.create(
        repo_id=repo_id,
        fps=int(fps),
        root=out,
        robot_type="unitree_g1",
        features=features,
        rgb_encoder=sim_video_encoder(),
    )
    for frames, states, actions, task in tqdm(
        episodes, desc="writing labelled episodes", disable=not progress
    ):
        for img, s, a in zip(frames, states, actions, strict=True):
            ds.add_frame(
                {"observation.images.ego_view": img, "observation.state": s, "action": a, "task": task}
            )
        ds.save_episode()
    ds.finalize()


def _resize(frames: np.ndarray, size: int) -> np.ndarray:
    if frames.shape[1] == size and frames.shape[2] == size:
        return frames
    x = torch.from_numpy(frames).permute(0, 3, 1, 2).float()
    x = nn.functional.interpolate(x, size=(size, size), mode="bilinear", antialias=True)
    return x.round().clamp(0, 255).byte().permute(0, 2, 3, 1).numpy()


def label_dataset(
    idm_dir,
    src,
    out,
    use_state: bool = True,
    camera: str = "observation.images.ego_view",
    progress: bool = True,
) -> dict:
    """Pseudo-label a LeRobot v3 dataset whose actions are withheld (never read). Provenance lines
    are carried over (so `neon synth validate` can rebuild each scene) and marked `actions: idm`."""
    from ..data.provenance import read_provenance

    labeler, layout = IDMLabeler(idm_dir), DatasetLayout(src)
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new folder")
    action_err, state_err = [], []  # (T, dims) |label - withheld truth| per episode

    def episodes():
        for ep in layout.episode_indices():
            rows = layout.episode_rows(ep)
            frames = _episode_frames(layout, ep, camera)
            states = np.stack(rows["observation.state"].to_numpy()) if use_state else None
            actions, states = labeler.label(frames, states)
            if "action" in rows:  # ground truth exists (our own renders): measure, never use
                action_err.append(np.abs(actions - np.stack(rows["action"].to_numpy())))
            if not use_state and "observation.state" in rows:
                state_err.append(np.abs(states - np.stack(rows["observation.state"].to_numpy())))
            yield (
                frames,
                states,
                actions,
                layout.tasks[int(rows["task_index"].iloc[0])],
            )

    tmp = out.with_name(f".{out.name}.partial")
    _write_labelled(
        tmp,
        f"neon/{out.name}",
        layout.fps,
        labeler.cfg.action_names,
        labeler.cfg.state_names,
        int(layout.features[camera]["shape"][0]),
        episodes(),
        progress,
    )
    prov = read_provenance(src)
    if prov:
        lines = [
            dict(p, actions=f"idm:{Path(idm_dir).name}", state="recorded" if use_state else "idm")
            for p in prov
        ]
        (tmp / "meta" / "provenance.jsonl").write_text("".join(json.dumps(p) + "\n" for p in lines))
    tmp.rename(out)
    return {
        "episodes": len(layout.episodes),
        "action_mae_vs_withheld_truth": float(np.concatenate(action_err).mean()) if action_err else None,
        "action_mae_by_group": _group_mae(action_err, labeler.cfg.action_names),
        "state_mae_by_group": _group_mae(state_err, labeler.cfg.state_names),  # video-only labelling
        "out": str(out),
    }


def _group_mae(errors: list[np.ndarray], names: list[str]) -> dict[str, float]:
    """Mean absolute error per body group (arms, waist, legs: rad; locomotion: command units)."""
    if not errors:
        return {}
    per_dim = np.concatenate(errors).mean(0)
    groups: dict[str, list[float]] = {}
    for name, err in zip(names, per_dim, strict=True):
        groups.setdefault(body_group(name), []).append(float(err))
    return {g: round(float(np.mean(v)), 5) for g, v in groups.items()}


def label_videos(idm_dir, folder, out, fps: float | None = None, progress: bool = True) -> dict:
    """Pseudo-label a folder of `<name>.mp4` + `<name>.txt` (the instruction), e.g. clips from a
    video world model. Frames are resized to the IDM's input; states come from the IDM."""
    import av

    labeler, folder, out = IDMLabeler(idm_dir), Path(folder), Path(out)
    clips = sorted(folder.glob("*.mp4"))
    if not clips:
        raise FileNotFoundError(f"no .mp4 files in {folder}")
    missing = [c.name for c in clips if not c.with_suffix(".txt").is_file()]
    if missing:
        raise FileNotFoundError(f"{missing} have no instruction file (<name>.txt next to <name>.mp4)")
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new folder")

    def episodes():
        for clip in clips:
            with av.open(str(clip)) as c:
                frames = np.stack([f.to_ndarray(format="rgb24") for f in c.decode(video=0)])
            frames = _resize(frames, labeler.cfg.frame_size)
            actions, states = labeler.label(frames)
            yield frames, states, actions, clip.with_suffix(".txt").read_text().strip()

    tmp = out.with_name(f".{out.name}.partial")
    _write_labelled(
        tmp,
        f"neon/{out.name}",
        fps or labeler.cfg.fps,
        labeler.cfg.action_names,
        labeler.cfg.state_names,
        labeler.cfg.frame_size,
        episodes(),
        progress,
    )
    tmp.rename(out)
    return {"episodes": len(clips), "out": str(out)}

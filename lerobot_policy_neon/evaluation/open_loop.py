"""Open-loop evaluation: query the policy every `action_horizon` steps on recorded observations and
compare its actions with the recorded ones, in physical units, per joint, per body group, overall.

    neon eval open-loop --policy.path=<checkpoint> --dataset.repo_id=neon/sim_reach \\
        [--dataset.root=<dir>] [--episodes 0 1 2] [--action-horizon 16] [--output-dir outputs/open_loop]

Writes `open_loop.json` and one PNG per episode: a panel per body group (ground truth solid,
prediction dashed, inference points marked) and a per-joint error bar chart, so a badly predicted
joint stands out at a glance.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..g1.embodiment import group_of, unit_of

GROUPS = ("arms", "waist", "legs", "locomotion")


def metrics(pred: np.ndarray, truth: np.ndarray, names: list[str]) -> dict:
    """MSE/MAE per joint, per group and overall, for (T, A) arrays in physical units."""
    err = pred - truth
    per_joint = {
        n: {
            "mse": float(np.mean(err[:, i] ** 2)),
            "mae": float(np.mean(np.abs(err[:, i]))),
            "unit": unit_of(n),
        }
        for i, n in enumerate(names)
    }
    per_group = {}
    for g in GROUPS:
        idx = [i for i, n in enumerate(names) if group_of(n) == g]
        if idx:
            per_group[g] = {
                "mse": float(np.mean(err[:, idx] ** 2)),
                "mae": float(np.mean(np.abs(err[:, idx]))),
            }
    overall = {"mse": float(np.mean(err**2)), "mae": float(np.mean(np.abs(err)))}
    return {"overall": overall, "per_group": per_group, "per_joint": per_joint, "frames": int(len(truth))}


def windowed_dataset(cfg, repo_id: str, root):
    """The recording with each camera's frame window as the policy's config asks for it."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    probe = LeRobotDataset(repo_id, root=root, video_backend="pyav")
    delta = {k: [i / probe.fps for i in cfg.observation_delta_indices] for k in cfg.cameras}
    return LeRobotDataset(repo_id, root=root, delta_timestamps=delta, video_backend="pyav")


@torch.no_grad()
def chunk_at(policy, pre, post, ds, t: int) -> np.ndarray:
    """The policy's chunk (physical units) at dataset frame t."""
    batch = {k: (v[None] if torch.is_tensor(v) else v) for k, v in ds[t].items()}
    return post(policy.predict_action_chunk(pre(batch)))[0].cpu().numpy()


@torch.no_grad()
def predict_episode(
    policy, pre, post, ds, lo: int, hi: int, horizon: int
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Predicted and recorded actions of frames lo..hi (dataset-relative), querying every `horizon`."""
    preds, truth, points = [], [], []
    for t in range(lo, hi, horizon):
        chunk = chunk_at(policy, pre, post, ds, t)
        n = min(horizon, hi - t, len(chunk))
        preds.append(chunk[:n])
        points.append(t - lo)
    truth = np.stack([np.asarray(ds.hf_dataset[i]["action"], dtype=np.float64) for i in range(lo, hi)])
    return np.concatenate(preds)[: hi - lo], truth, points


def plot_episode(
    path: Path,
    pred: np.ndarray,
    truth: np.ndarray,
    names: list[str],
    points: list[int],
    title: str,
    per_joint_mae: dict,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = [g for g in GROUPS if any(group_of(n) == g for n in names)]
    fig, axes = plt.subplots(len(groups) + 1, 1, figsize=(12, 3.0 * (len(groups) + 1)), squeeze=False)
    t = np.arange(len(truth))
    for ax, g in zip(axes[:-1, 0], groups, strict=True):
        idx = [i for i, n in enumerate(names) if group_of(n) == g]
        colors = plt.cm.tab20(np.linspace(0, 1, max(len(idx), 2)))
        for c, i in zip(colors, idx, strict=False):
            ax.plot(t, truth[:, i], color=c, lw=1.5, label=names[i].removesuffix(".q"))
            ax.plot(t, pred[:, i], color=c, lw=1.2, ls="--")
        for p in points:
            ax.axvline(p, color="0.7", lw=0.6, zorder=0)
        ax.set_ylabel(f"{g} [{unit_of(names[idx[0]])}]")
        ax.legend(fontsize=6, ncol=4, loc="upper right")
    axes[0, 0].set_title(f"{title}: recorded (solid) vs predicted (dashed); grey lines = inference points")
    axes[-2, 0].set_xlabel("frame")
    bar = axes[-1, 0]
    maes = [per_joint_mae[n]["mae"] for n in names]
    bar.bar(range(len(names)), maes, color=[plt.cm.tab10(GROUPS.index(group_of(n))) for n in names])
    bar.set_xticks(range(len(names)), [n.removesuffix(".q") for n in names], rotation=70, fontsize=7)
    bar.set_ylabel("MAE per joint")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def open_loop_eval(
    ckpt: str | Path,
    repo_id: str,
    root: str | Path | None = None,
    episodes: list[int] | None = None,
    action_horizon: int = 16,
    output_dir: str | Path = "outputs/open_loop",
    progress: bool = True,
) -> dict:
    from .checkpoint import load_policy

    policy, pre, post = load_policy(ckpt)
    cfg = policy.config
    if not 1 <= action_horizon <= cfg.chunk_size:
        raise ValueError(f"--action-horizon={action_horizon} must be in 1..{cfg.chunk_size} (the chunk size)")
    ds = windowed_dataset(cfg, repo_id, root)
    names = list(cfg.action_names)
    recorded = ds.meta.features["action"].get("names")
    if recorded and list(recorded) != names:
        raise ValueError(f"dataset action names {recorded} differ from the policy's {names}")
    eps = episodes if episodes is not None else list(range(ds.num_episodes))
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    report, all_pred, all_truth = {"episodes": {}}, [], []
    for ep in tqdm(eps, desc="open-loop", disable=not progress):
        if not 0 <= ep < ds.num_episodes:
            raise ValueError(f"episode {ep} is not in {repo_id} (0..{ds.num_episodes - 1})")
        lo, hi = (
            int(ds.meta.episodes["dataset_from_index"][ep]),
            int(ds.meta.episodes["dataset_to_index"][ep]),
        )
        policy.reset()
        pred, truth, points = predict_episode(policy, pre, post, ds, lo, hi, action_horizon)
        m = metrics(pred, truth, names)
        plot = out / f"episode_{ep:03d}.png"
        plot_episode(plot, pred, truth, names, points, f"episode {ep}", m["per_joint"])
        report["episodes"][str(ep)] = {**m, "plot": str(plot), "inference_points": points}
        all_pred.append(pred)
        all_truth.append(truth)
    report.update(metrics(np.concatenate(all_pred), np.concatenate(all_truth), names))
    report.update({"checkpoint": str(ckpt), "dataset": repo_id, "action_horizon": action_horizon})
    (out / "open_loop.json").write_text(json.dumps(report, indent=2))
    return report

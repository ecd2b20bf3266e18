"""Offline instruction following: in each recorded scene, does the policy's first chunk go where
its instruction says?

    neon eval instruction-follow --policy.path=<checkpoint> --dataset.repo_id=neon/heldout \\
        --dataset.root=<recording made with neon sim record --every-instruction> [--horizon 8]

Each scene of such a recording was recorded once per thing its instruction could name, so its
episodes start from the same frame and differ only in the words: at frame 0 only the words decide.
Per episode the policy predicts a chunk at frame 0 with that episode's instruction; its decision is
the scene's expert chunk nearest to it (mean squared error over the first `horizon` steps, physical
units). The follow rate is the share of decisions that are the named one's; chance is one over the
episodes per scene. No simulator runs: a quick check of grounding, not a success rate (that is
lerobot-eval's).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from tqdm import tqdm


def scene_groups(provenance: list[dict]) -> list[list[int]]:
    """Episode indices per scene (same task and seed), scenes with a single episode left out."""
    groups: dict[tuple, list[int]] = {}
    for ep, p in enumerate(provenance):
        groups.setdefault((p["task"], p["seed"]), []).append(ep)
    return [g for g in groups.values() if len(g) > 1]


def follow_rate(
    groups: list[list[int]],
    expert_chunk: Callable[[int], np.ndarray],
    predicted_chunk: Callable[[int], np.ndarray],
    progress: bool = False,
) -> dict:
    """Score first-chunk decisions; the callables map an episode index to a (horizon, A) chunk."""
    hits, named_err, other_err, chance = [], [], [], []
    for group in tqdm(groups, desc="instruction-follow", unit="scene", disable=not progress):
        experts = [expert_chunk(ep) for ep in group]
        for j, ep in enumerate(group):
            pred = predicted_chunk(ep)
            err = [float(np.mean((pred - x) ** 2)) for x in experts]
            hits.append(int(np.argmin(err)) == j)
            named_err.append(err[j])
            other_err += err[:j] + err[j + 1 :]
            chance.append(1 / len(group))
    if not hits:
        raise ValueError(
            "no scene has more than one episode: record with `neon sim record --every-instruction`"
        )
    return {
        "scenes": len(groups),
        "decisions": len(hits),
        "follow_rate": float(np.mean(hits)),
        "chance": float(np.mean(chance)),
        "mse_named": float(np.mean(named_err)),
        "mse_others": float(np.mean(other_err)),
    }


@torch.no_grad()
def instruction_follow(ckpt: str, repo_id: str, root: str, horizon: int = 8, progress: bool = True) -> dict:
    from ..data.provenance import read_provenance
    from .checkpoint import load_policy
    from .open_loop import chunk_at, windowed_dataset

    policy, pre, post = load_policy(ckpt)
    cfg = policy.config
    if not 1 <= horizon <= cfg.chunk_size:
        raise ValueError(f"--horizon={horizon} must be in 1..{cfg.chunk_size} (the chunk size)")
    ds = windowed_dataset(cfg, repo_id, root)
    provenance = read_provenance(root)
    if len(provenance) != ds.num_episodes:
        raise ValueError(
            f"{root} has {ds.num_episodes} episodes but {len(provenance)} provenance lines "
            "(meta/provenance.jsonl, written by neon sim record)"
        )
    start, end = ds.meta.episodes["dataset_from_index"], ds.meta.episodes["dataset_to_index"]

    def expert_chunk(ep: int) -> np.ndarray:
        lo, hi = int(start[ep]), int(end[ep])
        rows = [np.asarray(ds.hf_dataset[i]["action"]) for i in range(lo, min(hi, lo + horizon))]
        rows += [rows[-1]] * (horizon - len(rows))  # a short episode holds its last target
        return np.stack(rows)

    def predicted_chunk(ep: int) -> np.ndarray:
        policy.reset()
        return chunk_at(policy, pre, post, ds, int(start[ep]))[:horizon]

    report = follow_rate(scene_groups(provenance), expert_chunk, predicted_chunk, progress)
    return {**report, "checkpoint": str(ckpt), "dataset": str(root), "horizon": horizon}

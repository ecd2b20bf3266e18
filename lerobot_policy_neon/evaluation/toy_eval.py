"""Held-out action error of a checkpoint on a dataset, against the constant-mean predictor."""

from __future__ import annotations

from pathlib import Path

import torch


def load_policy(ckpt: str | Path, device: str = "cpu"):
    """A Neon checkpoint and its saved pre/post-processors, as lerobot-eval loads them."""
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

    from .. import modeling_neon

    policy = modeling_neon.NeonPolicy.from_pretrained(str(ckpt))
    policy.to(device).eval()
    pre = PolicyProcessorPipeline.from_pretrained(
        str(ckpt),
        config_filename="policy_preprocessor.json",
        overrides={"device_processor": {"device": device}},
    )
    post = PolicyProcessorPipeline.from_pretrained(
        str(ckpt),
        config_filename="policy_postprocessor.json",
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return policy, pre, post


@torch.no_grad()
def heldout_error(ckpt: str | Path, root: str | Path, repo_id: str, batch_size: int = 32) -> dict:
    """MSE (physical units) of the first predicted chunk step vs the recorded action, and the same
    for predicting the training mean of the action (from the checkpoint's normaliser stats)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    policy, pre, post = load_policy(ckpt)
    cfg = policy.config
    fps = LeRobotDataset(repo_id, root=root, video_backend="pyav").fps
    delta = {k: [i / fps for i in cfg.observation_delta_indices] for k in cfg.cameras}
    ds = LeRobotDataset(repo_id, root=root, delta_timestamps=delta, video_backend="pyav")
    loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=False)
    norm = next(s for s in pre.steps if type(s).__name__ == "NormalizerProcessorStep")
    mean = torch.as_tensor(norm.stats["action"]["mean"]).float()
    se_pol = se_mean = 0.0
    n = 0
    for batch in loader:
        target = batch["action"].float()
        out = post(policy.predict_action_chunk(pre(dict(batch))))[:, 0]
        se_pol += (out - target).square().sum().item()
        se_mean += (mean - target).square().sum().item()
        n += target.numel()
    return {
        "policy_mse": se_pol / n,
        "constant_mean_mse": se_mean / n,
        "ratio": se_pol / max(se_mean, 1e-12),
        "frames": len(ds),
    }

"""Load a Neon checkpoint with its saved processors, as LeRobot's own scripts do, and write its card.
Imports downward only: the policy imports the card's formatting (`model_card.py`), never this."""

from __future__ import annotations

import json
from pathlib import Path


def load_policy(ckpt: str | Path, device: str = "cpu", **overrides):
    """A Neon checkpoint and its saved pre/post-processors, as lerobot-eval loads them.
    `overrides`: NeonConfig fields that change how it runs, not what it learned (`narrate=True`)."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

    from .. import modeling_neon

    path = str(ckpt)
    # a Hub id is "owner/name"; anything else that is not a folder here is a mistyped local path
    # (huggingface_hub would answer with its repo-id rules instead)
    if (path.startswith((".", "/", "~")) or path.count("/") > 1) and not Path(path).expanduser().is_dir():
        raise FileNotFoundError(f"checkpoint {path}: no such folder (expected a pretrained_model folder)")
    config = None
    if overrides:
        config = PreTrainedConfig.from_pretrained(str(ckpt))
        for name, value in overrides.items():
            if not hasattr(config, name):
                raise AttributeError(f"load_policy: NeonConfig has no field {name!r}")
            setattr(config, name, value)
        config.__post_init__()  # re-validated (and speech turns narration on)
        if Path(ckpt).is_dir():
            config.pretrained_path = Path(ckpt)
    policy = modeling_neon.NeonPolicy.from_pretrained(str(ckpt), config=config)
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


def checkpoint_card(ckpt: str | Path, eval_info: str | Path | None = None) -> str:
    """The card for a local checkpoint folder (`.../checkpoints/<step>/pretrained_model`)."""
    from .model_card import card_markdown

    ckpt = Path(ckpt)
    policy, _, _ = load_policy(ckpt)
    train_file = ckpt / "train_config.json"
    train = json.loads(train_file.read_text()) if train_file.is_file() else None
    dataset = None
    if train and train.get("dataset", {}).get("repo_id"):
        try:
            from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

            meta = LeRobotDatasetMetadata(train["dataset"]["repo_id"], root=train["dataset"].get("root"))
            dataset = {"episodes": meta.total_episodes, "frames": meta.total_frames, "fps": meta.fps}
        except Exception:  # the dataset may not be on this machine: the card then omits its size
            dataset = None
    candidates = [Path(eval_info)] if eval_info else [ckpt / "eval_info.json", ckpt.parent / "eval_info.json"]
    info = next((json.loads(p.read_text()) for p in candidates if p.is_file()), None)
    total = sum(p.numel() for p in policy.parameters())
    return card_markdown(
        policy.config, policy.trainable_parameters(), total, train=train, dataset=dataset, eval_info=info
    )

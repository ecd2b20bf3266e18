"""Load a Neon checkpoint with its saved processors, as LeRobot's own scripts do."""

from __future__ import annotations

from pathlib import Path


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

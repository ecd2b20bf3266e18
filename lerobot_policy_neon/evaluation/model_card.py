"""Neon model cards: what a Neon user needs to know about a checkpoint, as the Hub README.

Used by the policy's `generate_model_card` hook (LeRobot calls it on `--policy.push_to_hub=true`)
and by `neon card <checkpoint>` to write the same README locally.
"""

from __future__ import annotations

from ..g1.embodiment import group_of, unit_of


def _eval_lines(eval_info: dict | None) -> list[str]:
    if not eval_info:
        return ["No evaluation results were found next to this checkpoint (`eval_info.json`)."]
    overall = eval_info.get("overall", {})
    lines = [
        f"- overall: {overall.get('pc_success', float('nan')):.1f}% success over "
        f"{overall.get('n_episodes', '?')} episodes (`lerobot-eval`)"
    ]
    for group, m in (eval_info.get("per_group") or {}).items():
        lines.append(
            f"- {group}: {m.get('pc_success', float('nan')):.1f}% over {m.get('n_episodes', '?')} episodes"
        )
    return lines


def card_markdown(
    config,
    trainable: int,
    total: int | None,
    *,
    train: dict | None = None,
    dataset: dict | None = None,
    eval_info: dict | None = None,
    repo_id: str | None = None,
) -> str:
    """The card body. `train` / `dataset` / `eval_info` are optional: missing parts say so."""
    name = repo_id or "<this checkpoint>"
    names = list(config.action_names)
    rows = "\n".join(f"| {i} | `{n}` | {group_of(n)} | {unit_of(n)} |" for i, n in enumerate(names))
    cams = ", ".join(f"`{c}`" for c in config.cameras) or "none"
    optional = [
        m
        for m, on in (
            ("end-effector state", config.use_eef_state),
            ("LiDAR", config.use_lidar),
            ("audio", config.use_audio),
        )
        if on
    ]
    total_txt = f"{total:,}" if total is not None else "not counted (backbone not loaded)"
    train = train or {}
    data_lines = ["Training data unknown (no `train_config.json` next to the checkpoint)."]
    if train.get("dataset"):
        d = train["dataset"]
        data_lines = [
            f"- dataset: `{d.get('repo_id')}`" + (f" (root `{d['root']}`)" if d.get("root") else "")
        ]
        if dataset:
            data_lines.append(
                f"- {dataset['episodes']} episodes, {dataset['frames']} frames at {dataset['fps']} fps"
            )
    recipe = (
        f"AdamW lr {config.optimizer_lr:g}, betas {tuple(config.optimizer_betas)}, weight decay "
        f"{config.optimizer_weight_decay:g}, grad clip {config.optimizer_grad_clip_norm:g}; warmup "
        f"{config.scheduler_warmup_steps} steps then cosine decay to {config.scheduler_decay_lr:g}"
    )
    if train.get("steps"):
        recipe += f"; {train['steps']} steps at batch size {train.get('batch_size')}"
    if config.feature_cache:
        recipe += "; decoder trained from a frozen-backbone feature cache"
    return f"""# Neon policy for the Unitree G1

A [Neon](https://pypi.org/project/lerobot_policy_neon/) vision-language-action policy (LeRobot
policy type `neon`): a frozen foundation backbone sees the camera clip and the instruction, a small
trainable decoder outputs {config.chunk_size}-step action chunks.

## Backbone
- id: `{config.backbone}` (revision `{config.backbone_revision or "default"}`), frozen: {config.freeze_backbone}
- select_layer: {config.select_layer if config.select_layer is not None else "family default"}
- input: {config.n_obs_frames} frames every {config.frame_stride} step(s) at {config.image_size}x{config.image_size} from {cams}

## Actions (control mode `{config.control_mode}`, {len(names)} dims, physical units)
| index | name | group | unit |
|---|---|---|---|
{rows}

`observation.state` has the same names in the same order (a locomotion command's state is the
measured base velocity). Chunk size {config.chunk_size}, {config.n_action_steps} steps executed per chunk.

## Modalities
cameras {cams}; proprioception `observation.state`; instruction text; optional: {", ".join(optional) or "none"}.

## Model
- head: `{config.head_type}` (Parameter Golf v2), conditioning `{config.conditioning}`, hidden {config.hidden_dim},
  {config.n_blocks} blocks, soft-cap {config.softcap:g}
- parameters: {trainable:,} trainable, {total_txt} total

## Training
{chr(10).join(data_lines)}
- recipe: {recipe}

## Evaluation
{chr(10).join(_eval_lines(eval_info))}

## Usage
```bash
pip install lerobot_policy_neon
lerobot-eval --policy.path={name} --env.type=neon_g1 --env.task=reach --eval.n_episodes=50
```
```python
from lerobot_policy_neon.modeling_neon import NeonPolicy
policy = NeonPolicy.from_pretrained("{name}")  # rebuilds the frozen backbone from its id
```
"""

"""Neon's pre/post-processor pipelines, built from LeRobot's own steps.

pre:  rename -> batch -> current state -> relative actions (joint or end-effector) -> normalize -> neon_task -> device
post: unnormalize -> absolute actions -> cpu
Every step LeRobot's loaders override by name is present, so a checkpoint reloads in
`lerobot-train --policy.path`, `lerobot-eval` and async inference.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import (
    AbsoluteActionsProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
    RelativeActionsProcessorStep,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)
from lerobot.utils.constants import ACTION, OBS_STATE

from .feature_keys import OBS_AUDIO, OBS_LIDAR

if TYPE_CHECKING:
    from .configuration_neon import NeonConfig


@ProcessorStepRegistry.register(name="neon_task_processor")
@dataclass
class NeonTaskProcessorStep(ProcessorStep):
    """Checks and cleans the instruction: one string per sample, whitespace collapsed."""

    task_key: str = "task"

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        comp = dict(transition.get(TransitionKey.COMPLEMENTARY_DATA) or {})
        task = comp.get(self.task_key)
        if task is None:
            raise KeyError(
                f"observation has no {self.task_key!r}: Neon needs an instruction string per sample"
            )
        if isinstance(task, str):
            task = [task]
        if not isinstance(task, (list, tuple)) or not all(isinstance(t, str) for t in task):
            got = (
                type(task).__name__
                if not isinstance(task, (list, tuple))
                else [type(t).__name__ for t in task]
            )
            raise TypeError(f"{self.task_key!r} must be a string or a list of strings, got {got}")
        comp[self.task_key] = [" ".join(t.split()) for t in task]
        new = transition.copy()
        new[TransitionKey.COMPLEMENTARY_DATA] = comp
        return new

    def get_config(self) -> dict[str, Any]:
        return {"task_key": self.task_key}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@ProcessorStepRegistry.register(name="neon_current_state")
@dataclass
class NeonCurrentStateStep(ProcessorStep):
    """observation.state (B, T_obs, A) -> its current row (B, A). LeRobot 0.6.1 stacks the frame
    window's delta indices onto every observation key; the policy and both relative action steps
    (action - state, end-effector deltas) use the current state only."""

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        obs = transition.get(TransitionKey.OBSERVATION) or {}
        state = obs.get(OBS_STATE)
        if state is None or state.ndim != 3:
            return transition
        return {**transition, TransitionKey.OBSERVATION: {**obs, OBS_STATE: state[:, -1]}}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def _with_relative_eef_action_stats(stats: dict | None) -> dict | None:
    """The dataset's statistics with `action` replaced by those of the relative-EE action."""
    from .processor_eef import RELATIVE_EEF_STATS_KEY

    if stats is None:
        return None
    if RELATIVE_EEF_STATS_KEY not in stats:
        raise ValueError(
            f"action_space='relative_eef' normalises with the relative-EE action statistics, but the "
            f"dataset's stats have no {RELATIVE_EEF_STATS_KEY!r} entry: run `neon data eef-stats "
            f"<dataset root>` on the dataset lerobot-train reads (the feature cache's dataset/ copy too)"
        )
    return {**stats, ACTION: stats[RELATIVE_EEF_STATS_KEY]}


def make_neon_pre_post_processors(
    config: NeonConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    dataset_meta=None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    if config.action_space == "relative_eef":
        dataset_stats = _with_relative_eef_action_stats(dataset_stats)
    steps = make_default_policy_processor_steps(config, dataset_stats)
    # a waveform is fed as recorded (the audio encoder makes its own log-mel features)
    steps.normalize.features.pop(OBS_AUDIO, None)
    # LiDAR points are scaled by the encoder (lidar_range_m): all-zero padding rows must stay zero
    steps.normalize.features.pop(OBS_LIDAR, None)
    names = list(config.action_feature_names or config.action_names)
    if config.action_space == "relative_eef":
        from .processor_eef import AbsoluteEEFActionsStep, RelativeEEFActionsStep

        relative = RelativeEEFActionsStep(enabled=True, action_names=names)
        absolute = AbsoluteEEFActionsStep(enabled=True, relative_step=relative)
    else:
        relative = RelativeActionsProcessorStep(
            enabled=config.use_relative_actions,
            exclude_joints=list(config.relative_exclude_joints),
            action_names=names,
        )
        absolute = AbsoluteActionsProcessorStep(enabled=config.use_relative_actions, relative_step=relative)
    pre = [
        steps.rename_observations,
        steps.add_batch_dim,
        NeonCurrentStateStep(),
        relative,
        steps.normalize,
        NeonTaskProcessorStep(),
        steps.to_device,
    ]
    post = [
        steps.unnormalize,
        absolute,
        steps.to_cpu,
    ]
    return make_policy_processor_pipelines(input_steps=pre, output_steps=post)

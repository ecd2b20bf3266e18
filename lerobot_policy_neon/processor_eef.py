"""LeRobot processor steps for Neon's relative end-effector action space.

The pair (`action_space=relative_eef`) subclasses LeRobot's relative/absolute action steps, so
LeRobot's factory re-pairs them after a checkpoint is loaded exactly as it does for joint-space
relative actions. The pre step turns the
batch's absolute joint-target chunks into relative-EE chunks (FK) and caches the state; the post
step turns predicted relative-EE chunks back into joint targets (IK from the cached state).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from lerobot.configs.types import PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import ProcessorStepRegistry
from lerobot.processor.relative_action_processor import (
    AbsoluteActionsProcessorStep,
    RelativeActionsProcessorStep,
)
from lerobot.utils.constants import OBS_STATE

RELATIVE_EEF_STATS_KEY = "action.relative_eef"  # where `neon data eef-stats` writes its statistics


def _per_sample(convert, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """Apply a numpy chunk conversion (state (A,), chunk (T, X)) -> (T, Y) to each sample of a
    (B, T, X) chunk or (B, X) single step, returning a tensor of the action's dtype and device."""
    chunks = action if action.ndim == 3 else action[:, None]
    s = state.detach().cpu().double().numpy()
    a = chunks.detach().cpu().double().numpy()
    out = torch.as_tensor(np.stack([convert(s[b], a[b]) for b in range(len(a))]), dtype=action.dtype)
    out = out.to(action.device)
    return out if action.ndim == 3 else out[:, 0]


@ProcessorStepRegistry.register("neon_relative_eef_actions")
@dataclass
class RelativeEEFActionsStep(RelativeActionsProcessorStep):
    """(B, T, A) absolute joint targets -> (B, T, R) relative end-effector actions, from FK."""

    _converter: Any = field(default=None, init=False, repr=False)

    def converter(self):
        """The FK/IK converter, built on first use (MuJoCo and mink load only when needed)."""
        if self._converter is None:
            from .g1.relative_eef import RelativeEEF

            if not self.action_names:
                raise ValueError("RelativeEEFActionsStep needs the joint-space action_names")
            self._converter = RelativeEEF(self.action_names)
        return self._converter

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        state = (transition.get(TransitionKey.OBSERVATION) or {}).get(OBS_STATE)
        if state is not None:
            self._last_state = state
        action = transition.get(TransitionKey.ACTION)
        if not self.enabled or action is None or state is None:
            return transition
        new = transition.copy()
        new[TransitionKey.ACTION] = _per_sample(self.converter().to_relative, state, action)
        return new

    def get_config(self) -> dict[str, Any]:
        return {"enabled": self.enabled, "action_names": self.action_names}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@ProcessorStepRegistry.register("neon_absolute_eef_actions")
@dataclass
class AbsoluteEEFActionsStep(AbsoluteActionsProcessorStep):
    """(B, T, R) relative end-effector actions -> (B, T, A) joint targets, by IK from the cached state."""

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        if not self.enabled:
            return transition
        if not isinstance(self.relative_step, RelativeEEFActionsStep):
            raise RuntimeError("AbsoluteEEFActionsStep needs its paired RelativeEEFActionsStep")
        state = self.relative_step.get_cached_state()
        if state is None:
            raise RuntimeError("AbsoluteEEFActionsStep: no state cached; run the preprocessor first")
        action = transition.get(TransitionKey.ACTION)
        if action is None:
            return transition
        new = transition.copy()
        new[TransitionKey.ACTION] = _per_sample(self.relative_step.converter().to_absolute, state, action)
        return new

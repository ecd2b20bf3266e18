"""lerobot-eval env processor for the G1 sim: LeRobot's `preprocess_observation` passes the env's
`robot_state` dict through as `observation.robot_state`; this step lifts its entries to the keys a
policy reads (`observation.eef_state`, `observation.lidar`), adding the batch dim a single env lacks.
`policy_batch` is the one observation -> policy batch conversion outside lerobot-eval, built the same way."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor.pipeline import ObservationProcessorStep, ProcessorStepRegistry

from ..feature_keys import OBS_ROBOT_STATE

SHAPES = {"eef_state": 1, "lidar": 2}  # unbatched ndim of each entry


@ProcessorStepRegistry.register(name="neon_g1_robot_state")
@dataclass
class NeonG1RobotStateStep(ObservationProcessorStep):
    def observation(self, observation):
        observation = dict(observation)
        extra = observation.pop(OBS_ROBOT_STATE, None) or {}
        for key, value in extra.items():
            observation[f"observation.{key}"] = value[None] if value.ndim == SHAPES.get(key, -1) else value
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def policy_batch(obs: dict, task: str) -> dict:
    """One env's gym observation as the policy's batch of one, exactly as lerobot-eval builds it:
    LeRobot's `preprocess_observation`, then this env processor, then the instruction."""
    from lerobot.envs.utils import preprocess_observation

    batch = NeonG1RobotStateStep().observation(preprocess_observation(obs))
    batch["task"] = [task]
    return batch

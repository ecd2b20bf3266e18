"""Neon: a LeRobot policy plugin for the Unitree G1 (policy type `neon`).

Importing this package registers the `neon` policy config and Neon's processor steps. It stays
light: every LeRobot CLI imports it at start-up, so models load only when a policy is built.
"""

from .configuration_neon import NeonConfig
from .g1.config_real import NeonG1Config
from .g1.config_sim import NeonG1ExpertConfig, NeonG1SimConfig
from .processor_neon import NeonTaskProcessorStep
from .sim.env_config import NeonG1EnvConfig

__all__ = [
    "NeonConfig",
    "NeonG1Config",
    "NeonG1EnvConfig",
    "NeonG1ExpertConfig",
    "NeonG1SimConfig",
    "NeonTaskProcessorStep",
]
__version__ = "0.2.0"

"""Neon: a LeRobot policy plugin for the Unitree G1 (policy type `neon`).

Importing this package imports nothing heavy. Neon's LeRobot registrations (the `neon` policy
config, the `neon_g1` env, the `neon_g1` / `neon_g1_sim` robots, the expert teleoperator and
Neon's processor steps) are made as soon as LeRobot is loaded: at once when it already is (every
LeRobot CLI imports LeRobot, then its plugins), else right after a later `import lerobot`. So the
robot side (`serving.client`, `g1.safety`, `serving.wire`) imports with neither torch nor LeRobot.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must be set before mujoco is imported
os.environ.setdefault("SVT_LOG", "0")  # the AV1 encoder otherwise prints its banner for every video

__version__ = "0.2.0"

# public name -> the module that defines (and, on import, registers) it
_EXPORTS = {
    "NeonConfig": "configuration_neon",
    "NeonG1Config": "g1.config_real",
    "NeonG1SimConfig": "sim.config_lerobot_robot",
    "NeonG1ExpertConfig": "sim.config_lerobot_robot",
    "NeonTaskProcessorStep": "processor_neon",
    "NeonG1EnvConfig": "sim.env_config",
}
__all__ = sorted(_EXPORTS)
_REGISTERING = sorted({*_EXPORTS.values(), "processor_eef"})  # processor_eef: Neon's EE action steps


def _register() -> None:
    """Import every registering module, except one whose import is what loaded LeRobot (it is
    still running, and registers itself when it completes)."""
    for module in _REGISTERING:
        name = f"{__name__}.{module}"
        spec = getattr(sys.modules.get(name), "__spec__", None)
        if not getattr(spec, "_initializing", False):
            importlib.import_module(name)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _RegisterAfterLeRobot(importlib.abc.MetaPathFinder):
    """Runs `_register` once the `lerobot` package has been executed, whoever imports it."""

    def find_spec(self, fullname, path, target=None):
        if fullname != "lerobot":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module):
            exec_module(module)
            _register()

        spec.loader.exec_module = exec_then_register
        return spec


if "lerobot" in sys.modules:
    _register()
else:
    sys.meta_path.insert(0, _RegisterAfterLeRobot())

"""Information-ablated experts: what a policy without the camera or without the words would get.

- `BlindExpert` hears the instruction and feels its own joints but cannot see: it plans in the
  scene it would have to assume, every placement at the middle of its range (`MeanRNG`), and
  executes that plan open loop (the imagined scene is simulated alongside, so its pushes and holds
  play out as the expert's would).
- `LanguageBlindExpert` sees everything but not the words: it picks uniformly among what the
  instruction could have named in this scene and does that perfectly.
- `StillActor` holds its starting pose (a task it passes is broken).
"""

from __future__ import annotations

import copy

import numpy as np

from .expert import ScriptedExpert
from .tasks import MeanRNG


class StillActor:
    def reset(self, env) -> None:
        self.hold = None

    def act(self, env, obs) -> np.ndarray:
        if self.hold is None:
            self.hold = np.array(
                [
                    0.0 if n.startswith("loco.") else v
                    for n, v in zip(env.names, obs["agent_pos"], strict=True)
                ],
                dtype=np.float32,
            )
        return self.hold


class BlindExpert:
    def __init__(self, env):
        from .env import NeonG1Env

        self.imagined = NeonG1Env(
            task=env.task, control_mode=env.control_mode, fps=env.metadata["render_fps"], cameras=()
        )
        self.expert = ScriptedExpert(self.imagined.model, env.control_mode, 1.0 / env.metadata["render_fps"])

    def reset(self, env) -> None:
        import mujoco

        imag = self.imagined
        imag.reset(seed=0)
        m, d = imag.model, imag.data
        d.qpos[imag.ix.qpos] = env.data.qpos[env.ix.qpos]  # proprioception: its own joints it knows
        d.ctrl[imag.ix.act] = env.data.ctrl[env.ix.act]
        imag.task_obj.reset(m, d, MeanRNG(), env.task_obj.phrasing)
        imag.task_obj.choose(**env.task_obj.slots())  # the instruction it hears
        mujoco.mj_forward(m, d)
        self.expert.reset(d)

    def act(self, env, obs) -> np.ndarray:
        action = self.expert.act(self.imagined.data, self.imagined.task_obj)
        self.imagined.step(action)
        return action


class LanguageBlindExpert:
    def __init__(self, env, seed: int = 0):
        self.expert = ScriptedExpert(env.model, env.control_mode, 1.0 / env.metadata["render_fps"])
        self.rng = np.random.default_rng(seed)

    def reset(self, env) -> None:
        options = env.task_obj.alternatives()
        self.guess = options[int(self.rng.integers(len(options)))]
        self.task = copy.deepcopy(env.task_obj)
        self.task.choose(**self.guess)
        self.expert.reset(env.data)

    def act(self, env, obs) -> np.ndarray:
        self.task.check(env.model, env.data)  # its own progress through its (guessed) task's stages
        return self.expert.act(env.data, self.task)

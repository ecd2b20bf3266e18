"""The simulated G1 as a LeRobot Robot, and the scripted expert as a LeRobot Teleoperator.

`lerobot-record --robot.type=neon_g1_sim --teleop.type=neon_g1_expert ...` records a LeRobot v3
dataset with the same keys as LeRobot's real `unitree_g1` robot (`kLeftElbow.q`, ...; cameras by
name), one task trial per LeRobot episode. LeRobot tells a robot nothing of its episodes, so the
sim robot keeps LeRobot's own clock: a trial starts with a new scene on the first observation of an
episode; after success (or the task's step limit) the robot holds its pose until the episode ends;
nothing resets inside an episode, and the next scene is set up once `episode_time_s` +
`reset_time_s` (the values given to `--dataset.*`, repeated as `--robot.*`) have passed since the
trial began, i.e. on the next episode's first observation. Actions pass the safety layer
(`g1/safety.py`) as on the real `neon_g1`; its watchdog steps the sim (holding, then damping) when no
action arrives in time.
"""

from __future__ import annotations

import time

import numpy as np
from lerobot.robots.robot import Robot
from lerobot.teleoperators.teleoperator import Teleoperator

from ..g1.embodiment import action_names
from ..g1.safety import SafeActuator
from .config_lerobot_robot import NeonG1ExpertConfig, NeonG1SimConfig

# Sim robots alive in this process, by id: the expert teleoperator drives the one with its id.
_SIMS: dict[str, NeonG1Sim] = {}


class NeonG1Sim(Robot):
    config_class = NeonG1SimConfig
    name = "neon_g1_sim"

    def __init__(self, config: NeonG1SimConfig):
        super().__init__(config)
        self.config = config
        self.names = action_names(config.control_mode)
        self.env = None
        self._episode = 0
        self._trial_t0: float | None = None  # wall time of the current trial's first observation
        self.actuator = SafeActuator(self.names, config.safety, self._step, tilt=lambda: self.env.tilt())

    @property
    def cameras(self) -> dict:
        """Rendered cameras (lerobot-record sizes its image writers from this)."""
        return {"ego_view": self.config.image_size}

    @property
    def observation_features(self) -> dict:
        feats = {n: float for n in self.names}
        feats["ego_view"] = (self.config.image_size, self.config.image_size, 3)
        return feats

    @property
    def action_features(self) -> dict:
        return {n: float for n in self.names}

    @property
    def is_connected(self) -> bool:
        return self.env is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def connect(self, calibrate: bool = True) -> None:
        from .env import NeonG1Env

        self.env = NeonG1Env(
            task=self.config.task,
            control_mode=self.config.control_mode,
            fps=self.config.fps,
            image_size=self.config.image_size,
        )
        _SIMS[self.id] = self
        self.new_episode()
        self._trial_t0 = None  # the trial's clock starts with LeRobot's first observation

    def new_episode(self) -> None:
        with self.actuator.lock:
            self._obs, _ = self.env.reset(seed=self.config.seed + self._episode)
            self._episode += 1
            self._steps, self._done = 0, False
            loco = np.array([n.startswith("loco.") for n in self.names])
            self.actuator.reset(np.where(loco, 0.0, self._obs["agent_pos"]))
        for listener in getattr(self, "listeners", []):
            listener()

    def estop(self) -> None:
        """Hold the arms, stop walking, until `reset_safety()`."""
        self.actuator.estop()

    def reset_safety(self) -> None:
        self.actuator.clear_latches()

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def get_observation(self) -> dict:
        now = time.monotonic()
        if self._trial_t0 is None:
            self._trial_t0 = now
        elif now - self._trial_t0 >= self.config.episode_time_s + self.config.reset_time_s:
            self.new_episode()  # LeRobot's episode and reset phase are over: this call opens the next
            self._trial_t0 = now
        with self.actuator.lock:  # rendered here, on the caller's thread (it owns the GL context)
            self._obs = self.env.observation()
            obs = {n: float(v) for n, v in zip(self.names, self._obs["agent_pos"], strict=True)}
            obs["ego_view"] = self._obs["pixels"]["ego_view"]
        return obs

    def send_action(self, action: dict) -> dict:
        """The command actually executed (after the safety layer), by name. Once the trial is over
        the robot holds: the action is ignored until the next episode's scene."""
        vec = self.actuator.submit(self.actuator.layer.last.copy() if self._done else action)
        return {n: float(v) for n, v in zip(self.names, vec, strict=True)}

    def _step(self, cmd: np.ndarray) -> None:
        terminated, _ = self.env.advance(cmd.astype(np.float32))
        self._steps += 1
        self._done = self._done or terminated or self._steps >= self.env.task_obj.max_steps

    def disconnect(self) -> None:
        self.actuator.close()
        if self.env is not None:
            self.env.close()
        self.env = None
        _SIMS.pop(self.id, None)


class NeonG1Expert(Teleoperator):
    config_class = NeonG1ExpertConfig
    name = "neon_g1_expert"

    def __init__(self, config: NeonG1ExpertConfig):
        super().__init__(config)
        self.config = config
        self.expert = None
        self._connected = False

    @property
    def action_features(self) -> dict:
        sim = _SIMS.get(self.id)
        return {n: float for n in sim.names} if sim else {}

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_calibrated(self) -> bool:
        return True

    def _sim(self) -> NeonG1Sim:
        sim = _SIMS.get(self.id)
        if sim is None:
            raise RuntimeError(
                f"no connected neon_g1_sim robot with id {self.id!r} in this process; the expert "
                f"teleoperator plays the simulated robot (--robot.type=neon_g1_sim)"
            )
        return sim

    def connect(self, calibrate: bool = True) -> None:
        self._connected = True  # lerobot-record connects the teleoperator before the robot

    def _attach(self, sim: NeonG1Sim) -> None:
        from .expert import ScriptedExpert

        self.expert = ScriptedExpert(sim.env.model, sim.config.control_mode, 1.0 / sim.config.fps)
        sim.listeners = [*getattr(sim, "listeners", []), lambda: self.expert.reset(sim.env.data)]
        self.expert.reset(sim.env.data)

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def get_action(self) -> dict:
        sim = self._sim()
        if self.expert is None:
            self._attach(sim)
        vec = self.expert.act(sim.env.data, sim.env.task_obj)
        return {n: float(v) for n, v in zip(sim.names, vec, strict=True)}

    def send_feedback(self, feedback: dict) -> None:
        pass

    def disconnect(self) -> None:
        self.expert, self._connected = None, False

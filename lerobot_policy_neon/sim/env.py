"""Gymnasium env of the G1 in MuJoCo, shaped for `lerobot-eval --env.type=neon_g1`.

Observation: {"pixels": {camera: uint8 HxWx3}, "agent_pos": state in control-mode order
[, "robot_state": {"eef_state": 14, "lidar": 128 x 4}]}; the state of a locomotion command is the measured base velocity (robot
frame). Action: the control mode's named targets (rad) and commands (m/s, rad/s).
"""

from __future__ import annotations

import copy

import gymnasium as gym
import mujoco
import numpy as np

from ..g1.embodiment import COMMAND_BY_KEY, JOINT_BY_KEY, JOINTS, STAND_POSE, action_names, limits
from ..g1.mjcf import G1Indices, build_model
from .lidar import HeadLidar
from .tasks import READY, make_task
from .variations import ModelDefaults, apply_to_model, apply_to_scene, load_ranges, sample

FALL_HEIGHT = 0.55  # pelvis below this (m) = a fall, in whole_body mode


def annotate(frame: np.ndarray, inset: np.ndarray, text: str, outcome: str) -> np.ndarray:
    """`frame` with `inset` in its top-left corner, `text` along the bottom and `outcome` on top."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    img.paste(Image.fromarray(inset), (4, 4))
    draw = ImageDraw.Draw(img)
    w, h = img.size
    draw.rectangle((0, h - 18, w, h), fill=(0, 0, 0))
    draw.text((4, h - 16), text[: w // 6], fill=(255, 255, 255))
    if outcome:
        color = (40, 200, 60) if outcome == "success" else (230, 50, 40)
        draw.rectangle((inset.shape[1] + 8, 4, w - 4, 22), fill=color)
        draw.text((inset.shape[1] + 12, 7), outcome[: w // 7], fill=(255, 255, 255))
    return np.asarray(img)


def slot_label(slots: dict | None) -> str:
    """What the instruction named (or the robot did) as one string ("red block", "push"): info
    values must keep one type across steps for gymnasium's vector envs; "" for none."""
    return ", ".join(str(v) for v in slots.values()) if slots else ""


def _yaw(mat: np.ndarray) -> float:
    return float(np.arctan2(mat[1, 0], mat[0, 0]))


def _quat_of(mat: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, mat.reshape(-1))
    return q


class NeonG1Env(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "reach",
        control_mode: str = "arms_only",
        fps: int = 10,
        image_size: int = 128,
        cameras: tuple[str, ...] = ("ego_view",),
        eef_state: bool = False,
        render_size: int = 256,
        render_mode: str = "rgb_array",
        variations=None,
        lidar: bool = False,
        phrasing: str = "train",
    ):
        self.task_obj = make_task(task)
        self.phrasing = phrasing
        if control_mode == "whole_body" and not self.task_obj.whole_body_ok:
            raise ValueError(
                f"task {task!r} needs the locomotion commands; use control_mode arms_only or upper_body"
            )
        self.task = task
        self.task_description = ""
        self.control_mode = control_mode
        self.names = action_names(control_mode)
        self.model = build_model(
            self.task_obj.scene, "floating" if control_mode == "whole_body" else "planar"
        )
        self.data = mujoco.MjData(self.model)
        self.ix = G1Indices(self.model)
        self.n_substeps = max(1, round(1.0 / (fps * self.model.opt.timestep)))
        self.metadata = {**self.metadata, "render_fps": fps}
        self.image_size, self.cameras, self.render_size, self.render_mode = (
            image_size,
            tuple(cameras),
            render_size,
            render_mode,
        )
        self.eef_state = eef_state
        lo, hi = limits(self.names)
        self.action_space = gym.spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)
        obs = {
            "pixels": gym.spaces.Dict(
                {c: gym.spaces.Box(0, 255, (image_size, image_size, 3), np.uint8) for c in self.cameras}
            ),
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (len(self.names),), np.float32),
        }
        extra = {}
        if eef_state:
            extra["eef_state"] = gym.spaces.Box(-np.inf, np.inf, (14,), np.float32)
        self.lidar = HeadLidar(self.model) if lidar else None
        if lidar:
            extra["lidar"] = gym.spaces.Box(-np.inf, np.inf, (self.lidar.n, 4), np.float32)
        if extra:  # LeRobot's preprocess_observation passes `robot_state` through as a dict
            obs["robot_state"] = gym.spaces.Dict(extra)
        self.observation_space = gym.spaces.Dict(obs)
        self.variation_ranges = load_ranges(variations) if variations is not None else None
        self.variation: dict | None = None  # the values the last reset applied
        self._model_defaults: ModelDefaults | None = None
        self._renderers: dict[int, mujoco.Renderer] = {}
        if self.variation_ranges is not None:
            self._private_model()
        self._ready_q = self._solve_ready_pose()
        self._joint_act = {j.key: self.ix.act[i] for i, j in enumerate(JOINTS)}
        self._joint_q = {j.key: self.ix.qpos[i] for i, j in enumerate(JOINTS)}

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """options: "variation" (scene randomisation values to replay), "slots" (same scene, the
        instruction names another of `task_obj.alternatives()`), "instruction" (this text instead)."""
        super().reset(seed=seed)
        variation = (options or {}).get("variation")
        if variation is not None or self.variation_ranges is not None:
            # one draw either way, so a replay with the recorded values sees the same task placement
            vrng = np.random.default_rng(self.np_random.integers(2**63))
            if variation is None:
                variation = sample(self.variation_ranges, vrng)
        if variation is not None:
            self._vary_looks(variation)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.ix.qpos] = self._ready_q + self.np_random.normal(0.0, 0.03, size=29) * self._arm_mask()
        if not self.ix.planar:
            d.qpos[self.ix.free_qpos : self.ix.free_qpos + 7] = [0, 0, 0.79, 1, 0, 0, 0]
        d.ctrl[self.ix.act] = d.qpos[self.ix.qpos]
        self.task_description = self.task_obj.reset(m, d, self.np_random, self.phrasing)
        if (options or {}).get("slots"):  # the same scene, the instruction naming something else
            self.task_obj.choose(**options["slots"])
            self.task_description = self.task_obj.restate()
        if (options or {}).get("instruction") is not None:  # any text at all, e.g. nonsense
            self.task_description = str(options["instruction"])
        if variation is not None:
            apply_to_scene(m, d, self.task_obj, variation)
        self.variation = variation
        mujoco.mj_forward(m, d)
        self._steps, self._outcome = 0, ""
        return self._obs(), self._info(False)

    def step(self, action):
        terminated, info = self.advance(action)
        return self._obs(), float(info["is_success"]), terminated, False, info

    def observation(self) -> dict:
        """The current observation, rendered now (what `step` and `reset` return)."""
        return self._obs()

    def advance(self, action) -> tuple[bool, dict]:
        """`step` without rendering an observation: (terminated, info). Rendering stays on the
        thread that owns the GL context while, e.g., a safety watchdog thread advances the physics."""
        action = self._check_action(action)
        d = self.data
        for name, value in zip(self.names, action, strict=True):
            if name in JOINT_BY_KEY:
                d.ctrl[self._joint_act[name]] = value
        if self.ix.planar:
            cmd = np.array([action[self.names.index(k)] if k in self.names else 0.0 for k in COMMAND_BY_KEY])
            yaw = d.qpos[self.ix.base_qpos[2]]
            c, s = np.cos(yaw), np.sin(yaw)
            d.ctrl[self.ix.base_act] = [c * cmd[0] - s * cmd[1], s * cmd[0] + c * cmd[1], cmd[2]]
        for _ in range(self.n_substeps):
            mujoco.mj_step(self.model, d)
        self._steps += 1
        success, failure = self.task_obj.check(self.model, d)
        fell = (not self.ix.planar) and self._fallen()
        done = bool(success or fell or failure)
        self._outcome = "success" if success else (f"failed: {failure or 'fell'}" if done else "")
        return done, self._info(success, fell, failure)

    def render(self):
        """The evaluation video frame: a camera on the table and both hands (the robot, where it
        walks), the ego view as an inset, the instruction, and the outcome once there is one."""
        return annotate(
            self._render(self.task_obj.render_camera, self.render_size),
            self._render("ego_view", self.render_size // 3),
            self.task_description,
            self._outcome,
        )

    def close(self):
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    # ------------------------------------------------------------------ helpers
    def _private_model(self) -> None:
        """build_model is cached and shared between envs: vary a private copy."""
        if self._model_defaults is None:
            self.model = copy.deepcopy(self.model)
            self.data = mujoco.MjData(self.model)
            self.close()
            if self.lidar is not None:
                self.lidar = HeadLidar(self.model)
            self._model_defaults = ModelDefaults(self.model)

    def _vary_looks(self, variation: dict) -> None:
        self._private_model()
        apply_to_model(self.model, self._model_defaults, variation)

    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (len(self.names),):
            raise ValueError(
                f"action has shape {a.shape}, expected ({len(self.names)},) for control_mode "
                f"{self.control_mode!r}: {list(self.names)}"
            )
        bad = [self.names[i] for i in np.flatnonzero(~np.isfinite(a))]
        if bad:
            raise ValueError(f"action contains NaN/inf for {bad}")
        return np.clip(a, self.action_space.low, self.action_space.high)

    def _arm_mask(self) -> np.ndarray:
        return np.array([1.0 if j.group.endswith("_arm") else 0.0 for j in JOINTS])

    def _solve_ready_pose(self) -> np.ndarray:
        """Arm joints that put the hands at the READY points (IK once per env, from the stand pose)."""
        from .expert import ScriptedExpert

        d = mujoco.MjData(self.model)
        stand = np.array([STAND_POSE[j.key] for j in JOINTS])
        d.qpos[self.ix.qpos] = stand
        if not self.ix.planar:
            d.qpos[self.ix.free_qpos : self.ix.free_qpos + 7] = [0, 0, 0.79, 1, 0, 0, 0]
        mujoco.mj_forward(self.model, d)
        expert = ScriptedExpert(self.model, "whole_body", 0.1)
        expert.reset(d)

        class _Hold:
            def plan(self, model, data):
                from .tasks import Waypoints

                return Waypoints(left=READY["left"].copy(), right=READY["right"].copy())

        for _ in range(40):
            d.qpos[self.ix.qpos] = expert.act(d, _Hold())
            mujoco.mj_kinematics(self.model, d)
        return d.qpos[self.ix.qpos].copy()

    def base_velocity(self) -> np.ndarray:
        """Measured (vx, vy, yaw rate) in the robot frame."""
        d = self.data
        if self.ix.planar:
            v = d.qvel[self.ix.base_dof]
            yaw = d.qpos[self.ix.base_qpos[2]]
        else:
            v = d.qvel[self.ix.free_dof : self.ix.free_dof + 6][[0, 1, 5]]
            yaw = _yaw(d.body("pelvis").xmat.reshape(3, 3))
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])

    def state(self) -> np.ndarray:
        d = self.data
        vel = None
        out = []
        for name in self.names:
            if name in JOINT_BY_KEY:
                out.append(d.qpos[self._joint_q[name]])
            else:
                vel = self.base_velocity() if vel is None else vel
                out.append(vel[list(COMMAND_BY_KEY).index(name)])
        return np.asarray(out, dtype=np.float32)

    def eef(self) -> np.ndarray:
        """Both hands' position + quaternion (w, x, y, z) in the pelvis frame: 14 values."""
        d = self.data
        p0, r0 = d.body("pelvis").xpos, d.body("pelvis").xmat.reshape(3, 3)
        out = []
        for side in ("left", "right"):
            site = d.site(f"{side}_hand")
            out += list(r0.T @ (site.xpos - p0)) + list(_quat_of(r0.T @ site.xmat.reshape(3, 3)))
        return np.asarray(out, dtype=np.float32)

    def tilt(self) -> float:
        """The pelvis tilt from upright (rad), what the G1's IMU gives the safety layer."""
        return float(np.arccos(np.clip(self.data.body("pelvis").xmat.reshape(3, 3)[2, 2], -1.0, 1.0)))

    def _fallen(self) -> bool:
        return bool(self.data.body("pelvis").xpos[2] < FALL_HEIGHT or self.tilt() > np.radians(45))

    def _render(self, camera: str, size: int) -> np.ndarray:
        r = self._renderers.get(size)
        if r is None:
            r = self._renderers[size] = mujoco.Renderer(self.model, size, size)
        r.update_scene(self.data, camera=camera)
        return r.render().copy()

    def _obs(self) -> dict:
        obs = {
            "pixels": {c: self._render(c, self.image_size) for c in self.cameras},
            "agent_pos": self.state(),
        }
        extra = {}
        if self.eef_state:
            extra["eef_state"] = self.eef()
        if self.lidar is not None:
            extra["lidar"] = self.lidar.scan(self.data)
        if extra:
            obs["robot_state"] = extra
        return obs

    def _info(self, success: bool, fell: bool = False, failure: str | None = None) -> dict:
        return {
            "is_success": bool(success),
            "fell": bool(fell),
            "failure": failure or ("fell" if fell else ""),
            "task": self.task_description,
            "executed": slot_label(self.task_obj.executed(success, failure)),
            **self.task_obj.info(),
        }

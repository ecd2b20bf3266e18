"""Scripted expert: task-space hand motion through differential IK with mink.

The task gives hand waypoints; the expert moves each hand towards its waypoint at a bounded speed,
solves IK for the arm joints only (every other DoF is frozen as an equality constraint), respects
joint position and velocity limits, and emits joint targets in the control mode's action layout.
"""

from __future__ import annotations

import mink
import numpy as np

from ..g1.embodiment import JOINT_BY_KEY, JOINTS, STAND_POSE, action_names
from .tasks import READY, Task

HAND_SPEED = 0.35  # m/s, task-space speed limit of each hand
JOINT_SPEED = 3.0  # rad/s, IK velocity limit on arm joints
IK_ITERS = 3


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class ScriptedExpert:
    def __init__(self, model, control_mode: str, control_dt: float):
        self.model, self.dt, self.names = model, control_dt, action_names(control_mode)
        self.config = mink.Configuration(model)
        self.hands = {
            s: mink.FrameTask(f"{s}_hand", "site", position_cost=1.0, orientation_cost=0.15, lm_damping=1e-2)
            for s in ("left", "right")
        }
        self.posture = mink.PostureTask(model, cost=1e-3)
        arm = [j for j in JOINTS if j.group.endswith("_arm")]
        arm_dofs = {int(model.jnt_dofadr[model.joint(j.mjcf).id]) for j in arm}
        self.freeze = mink.DofFreezingTask(
            model, dof_indices=[i for i in range(model.nv) if i not in arm_dofs]
        )
        self.limits = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(model, {j.mjcf: JOINT_SPEED for j in arm}),
        ]
        self.qadr = {j.key: int(model.jnt_qposadr[model.joint(j.mjcf).id]) for j in JOINTS}

    def reset(self, data) -> None:
        self.config.update(data.qpos)
        self.posture.set_target(self.config.q.copy())

    def act(self, data, task: Task) -> np.ndarray:
        """One control step: the action (control-mode order) the expert sends now."""
        wp = task.plan(self.model, data)
        self.config.update(data.qpos)
        for side, frame_task in self.hands.items():
            goal = getattr(wp, side)
            goal = self._ready(data, side) if goal is None else goal
            hand = data.site(f"{side}_hand").xpos
            step = goal - hand
            max_step = HAND_SPEED * self.dt
            if np.linalg.norm(step) > max_step:
                step = step / np.linalg.norm(step) * max_step
            rot = mink.SO3.from_matrix(data.body("pelvis").xmat.reshape(3, 3) @ _rot_z(wp.yaw.get(side, 0.0)))
            frame_task.set_target(mink.SE3.from_rotation_and_translation(rot, hand + step))
        for _ in range(IK_ITERS):
            vel = mink.solve_ik(
                self.config,
                [*self.hands.values(), self.posture],
                self.dt / IK_ITERS,
                "daqp",
                damping=1e-3,
                limits=self.limits,
                constraints=[self.freeze],
            )
            self.config.integrate_inplace(vel, self.dt / IK_ITERS)
        q = self.config.q
        out = []
        for name in self.names:
            if name in JOINT_BY_KEY:
                out.append(
                    q[self.qadr[name]] if JOINT_BY_KEY[name].group.endswith("_arm") else STAND_POSE[name]
                )
            else:
                cmd = wp.base_cmd if wp.base_cmd is not None else np.zeros(3)
                out.append(cmd[("loco.vx", "loco.vy", "loco.yaw_rate").index(name)])
        return np.asarray(out, dtype=np.float32)

    @staticmethod
    def _ready(data, side: str) -> np.ndarray:
        """READY is given in the pelvis frame at the origin; follow the base when it moves."""
        p, mat, r = data.body("pelvis").xpos, data.body("pelvis").xmat.reshape(3, 3), READY[side]
        xy = mat @ np.array([r[0], r[1], 0.0])
        return np.array([p[0] + xy[0], p[1] + xy[1], r[2]])


class ExpertActor:
    """The scripted expert behind the actor interface episode recorders use: reset(env), act(env, obs)."""

    def __init__(self, env):
        self.expert = ScriptedExpert(env.model, env.control_mode, 1.0 / env.metadata["render_fps"])

    def reset(self, env) -> None:
        self.expert.reset(env.data)

    def act(self, env, obs) -> np.ndarray:
        return self.expert.act(env.data, env.task_obj)

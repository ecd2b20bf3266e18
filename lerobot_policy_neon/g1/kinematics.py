"""Hand forward and inverse kinematics of the G1's arms, in the pelvis frame, on the sim's MJCF.

FK: arm (and waist) joint values -> each hand site's position and rotation relative to the pelvis,
the same 14-value end-effector state the sim reports (xyz + quaternion w, x, y, z per hand).
IK: hand pose targets -> arm joint values, by damped least squares with mink (joint limits
respected, every non-arm DoF frozen), seeded with the previous solution.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np

from .embodiment import JOINT_BY_KEY, JOINTS, STAND_POSE

SIDES = ("left", "right")
ARM_KEYS = {s: [j.key for j in JOINTS if j.group == f"{s}_arm"] for s in SIDES}
IK_ITERS = 20
IK_DT = 0.05


def quat_of(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).reshape(-1))
    return q


class G1Kinematics:
    """FK/IK for both hands over the joint keys of `names` (other joints stay at the stand pose)."""

    def __init__(self, names: list[str] | tuple[str, ...]):
        from .mjcf import build_model

        self.model = build_model("floor", "planar")
        self.data = mujoco.MjData(self.model)
        self.names = list(names)
        self.joint_cols = {n: i for i, n in enumerate(self.names) if n in JOINT_BY_KEY}
        missing = [k for s in SIDES for k in ARM_KEYS[s] if k not in self.joint_cols]
        if missing:
            raise ValueError(f"end-effector kinematics needs every arm joint; missing {missing}")
        self.qadr = {j.key: int(self.model.jnt_qposadr[self.model.joint(j.mjcf).id]) for j in JOINTS}
        self.stand = self.data.qpos.copy()
        for key, value in STAND_POSE.items():
            if key in self.qadr:
                self.stand[self.qadr[key]] = value
        self.config = mink.Configuration(self.model)
        self.tasks = {
            s: mink.FrameTask(f"{s}_hand", "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3)
            for s in SIDES
        }
        self.posture = mink.PostureTask(self.model, cost=1e-4)
        arm_dofs = {
            int(self.model.jnt_dofadr[self.model.joint(JOINT_BY_KEY[k].mjcf).id])
            for s in SIDES
            for k in ARM_KEYS[s]
        }
        self.freeze = mink.DofFreezingTask(
            self.model, dof_indices=[i for i in range(self.model.nv) if i not in arm_dofs]
        )
        self.limits = [mink.ConfigurationLimit(self.model)]

    def _qpos(self, joints: np.ndarray) -> np.ndarray:
        q = self.stand.copy()
        for name, col in self.joint_cols.items():
            q[self.qadr[name]] = joints[col]
        return q

    def _poses(self, qpos: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        p0, r0 = self.data.body("pelvis").xpos, self.data.body("pelvis").xmat.reshape(3, 3)
        out = {}
        for s in SIDES:
            site = self.data.site(f"{s}_hand")
            out[s] = (r0.T @ (site.xpos - p0), r0.T @ site.xmat.reshape(3, 3))
        return out

    def fk(self, joints: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{side: (position (3,), rotation (3, 3))} in the pelvis frame for one row in `names` order."""
        return self._poses(self._qpos(np.asarray(joints, dtype=np.float64)))

    def eef_state(self, joints: np.ndarray) -> np.ndarray:
        """The sim's 14-value end-effector state computed from joint values: (..., A) -> (..., 14)."""
        joints = np.asarray(joints, dtype=np.float64)
        flat = joints.reshape(-1, joints.shape[-1])
        rows = []
        for row in flat:
            poses = self.fk(row)
            rows.append(np.concatenate([np.concatenate([poses[s][0], quat_of(poses[s][1])]) for s in SIDES]))
        return np.asarray(rows, dtype=np.float32).reshape(*joints.shape[:-1], 14)

    def ik(self, targets: dict[str, tuple[np.ndarray, np.ndarray]], seed: np.ndarray) -> np.ndarray:
        """Arm joint values reaching the pelvis-frame hand poses `targets`, starting from the row
        `seed` (`names` order); non-arm columns of the result are copied from the seed."""
        seed = np.asarray(seed, dtype=np.float64)
        qpos = self._qpos(seed)
        self._poses(qpos)
        p0, r0 = self.data.body("pelvis").xpos.copy(), self.data.body("pelvis").xmat.reshape(3, 3).copy()
        self.config.update(qpos)
        self.posture.set_target(qpos)
        for s, (pos, rot) in targets.items():
            world = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(r0 @ rot), p0 + r0 @ pos)
            self.tasks[s].set_target(world)
        for _ in range(IK_ITERS):
            vel = mink.solve_ik(
                self.config,
                [*self.tasks.values(), self.posture],
                IK_DT,
                "daqp",
                damping=1e-4,
                limits=self.limits,
                constraints=[self.freeze],
            )
            self.config.integrate_inplace(vel, IK_DT)
        out = seed.copy()
        for s in SIDES:
            for key in ARM_KEYS[s]:
                out[self.joint_cols[key]] = self.config.q[self.qadr[key]]
        return out

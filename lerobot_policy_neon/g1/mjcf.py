"""Compile a scene with the G1 base either floating (whole_body) or planar (arms_only, upper_body).

Planar base: a STAND-IN for a learned whole-body/locomotion controller. The pelvis rides on two
slide joints and a yaw hinge driven by velocity servos from (vx, vy, yaw rate); legs are held at
the stand pose and do not touch the floor, so there is no balance to lose. It moves the robot
like a perfect walking controller would; it does not walk.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

from .embodiment import JOINTS, STAND_POSE

ASSETS = Path(__file__).parent / "assets"
PELVIS_HEIGHT = 0.793
BASE_JOINTS = ("base_x", "base_y", "base_yaw")
BASE_GAINS = {"base_x": 4000.0, "base_y": 4000.0, "base_yaw": 400.0}


def _planar(spec: mujoco.MjSpec) -> None:
    pelvis = spec.body("pelvis")
    spec.delete(pelvis.joints[0])
    pelvis.pos = [0, 0, PELVIS_HEIGHT]
    for name, jtype, axis in (
        ("base_x", mujoco.mjtJoint.mjJNT_SLIDE, (1, 0, 0)),
        ("base_y", mujoco.mjtJoint.mjJNT_SLIDE, (0, 1, 0)),
        ("base_yaw", mujoco.mjtJoint.mjJNT_HINGE, (0, 0, 1)),
    ):
        j = pelvis.add_joint(name=name, type=jtype, axis=list(axis))
        j.armature, j.frictionloss = 0.0, 0.0
    for name in BASE_JOINTS:
        act = spec.add_actuator(name=f"{name}_vel", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_velocity(kv=BASE_GAINS[name])
    # Legs hover at the stand pose: no foot/leg contact with the floor.
    leg_bodies = {j.mjcf.replace("_joint", "_link") for j in JOINTS if j.group.endswith("_leg")}
    for g in spec.geoms:
        if g.parent.name in leg_bodies:
            g.contype, g.conaffinity = 0, 0


@lru_cache(maxsize=8)
def build_model(scene: str, base: str) -> mujoco.MjModel:
    """scene: 'table' | 'floor'; base: 'planar' | 'floating'."""
    path = ASSETS / f"scene_{scene}.xml"
    if not path.is_file():
        raise ValueError(
            f"no scene {scene!r}; available: {sorted(p.stem[6:] for p in ASSETS.glob('scene_*.xml'))}"
        )
    spec = mujoco.MjSpec.from_file(str(path))
    for key in list(spec.keys):
        spec.delete(key)
    if base == "planar":
        _planar(spec)
    elif base != "floating":
        raise ValueError(f"base={base!r}; expected 'planar' or 'floating'")
    return spec.compile()


class G1Indices:
    """Name-derived addresses of the G1's joints and actuators in a compiled model."""

    def __init__(self, model: mujoco.MjModel):
        self.qpos = np.array([model.jnt_qposadr[model.joint(j.mjcf).id] for j in JOINTS])
        self.dof = np.array([model.jnt_dofadr[model.joint(j.mjcf).id] for j in JOINTS])
        self.act = np.array([model.actuator(j.mjcf).id for j in JOINTS])
        self.key = {j.key: i for i, j in enumerate(JOINTS)}
        self.planar = model.njnt > 0 and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "base_x") >= 0
        if self.planar:
            self.base_qpos = np.array([model.jnt_qposadr[model.joint(n).id] for n in BASE_JOINTS])
            self.base_dof = np.array([model.jnt_dofadr[model.joint(n).id] for n in BASE_JOINTS])
            self.base_act = np.array([model.actuator(f"{n}_vel").id for n in BASE_JOINTS])
        else:
            free = model.joint("floating_base_joint")
            self.free_qpos, self.free_dof = model.jnt_qposadr[free.id], model.jnt_dofadr[free.id]
        self.stand = np.array([STAND_POSE[j.key] for j in JOINTS])

"""Loco-manipulation axis: the G1 starts 1-2 m from the table, facing roughly towards it; it must
walk up (locomotion commands) and then hold a hand on the red marker over the table. Only the
camera tells where the robot stands and where the marker is.

The walking is the planar-base STAND-IN (g1/mjcf.py): velocity servos move the pelvis as a
perfect walking controller would; no legs walk.
"""

from __future__ import annotations

import numpy as np

from .base import HOLD_STEPS, REACH_TOL, Hold, Task, Waypoints, hand_pos, nearest_hand, set_mocap
from .skills import base_error, walk_command
from .spatial import REACH_X, REACH_Y, REACH_Z

STAND = np.zeros(2)  # where the robot stands at the table (the table tasks' base pose)


def set_base(model, data, x: float, y: float, yaw: float) -> None:
    for joint, value in (("base_x", x), ("base_y", y), ("base_yaw", yaw)):
        data.qpos[model.jnt_qposadr[model.joint(joint).id]] = value


class WalkAndTouch(Task):
    name = "walk_and_touch"
    axis = "loco"
    render_camera = "overview"  # follows the robot as it walks up
    max_steps = 90
    whole_body_ok = False  # the walk needs the planar base's locomotion commands
    templates = (
        "walk to the table and touch the red marker",
        "go over to the table and reach the red ball",
        "step up to the table, then put a hand on the red dot",
    )
    heldout_templates = ("approach the table and tap the red sphere",)

    def _reset(self, model, data, rng):
        dist, bearing = rng.uniform(1.0, 1.8), rng.uniform(-0.5, 0.5)
        self.start = np.array([-dist * np.cos(bearing), -dist * np.sin(bearing), rng.uniform(-0.35, 0.35)])
        set_base(model, data, *self.start)
        self.target = np.array([rng.uniform(*REACH_X), rng.uniform(*REACH_Y), rng.uniform(*REACH_Z)])
        set_mocap(model, data, "marker", self.target)
        self.hold, self.arrived = Hold(HOLD_STEPS), False
        return self._say(rng)

    def check(self, model, data):
        near = any(np.linalg.norm(hand_pos(data, s) - self.target) < REACH_TOL for s in ("left", "right"))
        return self.hold.update(near), None

    def plan(self, model, data):
        dist, dyaw = base_error(data, STAND)
        if not self.arrived and (dist > 0.02 or dyaw > 0.03):
            return Waypoints(base_cmd=walk_command(data, STAND))
        self.arrived = True
        return Waypoints(**{nearest_hand(self.target): self.target}, base_cmd=walk_command(data, STAND))

    def info(self):
        return {"start": self.start.tolist(), "target": self.target.tolist()}

"""Spatial axis: where the target is decides what to do, and only the camera says where.

`reach_point`: the marker is drawn over the whole reachable workspace in x, y and z; either hand
must hold within 3 cm of it for 5 control steps. `push_to_disc`: the goal disc is drawn around the
block in any direction from left through ahead to right; the block must come to rest on it.
"""

from __future__ import annotations

import numpy as np

from .base import (
    BLOCK_HALF,
    HOLD_STEPS,
    REACH_TOL,
    TABLE_TOP,
    Hold,
    Task,
    Waypoints,
    body_pos,
    body_speed,
    hand_pos,
    nearest_hand,
    set_free_body,
    set_mocap,
)
from .skills import PushSkill, push_overreach

# The hand's reachable workspace with the palm level (measured with the scripted expert: far, low
# points beyond x = 0.40 or below z = 0.86 are not reached within 3 cm).
REACH_X, REACH_Y, REACH_Z = (0.22, 0.40), (-0.28, 0.28), (0.86, 1.0)
DISC_TOL = 0.04  # block centre to disc centre (m): the 5 cm block lies (mostly) on the 12 cm disc
REST_SPEED = 0.02  # m/s: below this the block is at rest


class ReachPoint(Task):
    name = "reach_point"
    axis = "spatial"
    max_steps = 50
    templates = (
        "touch the red marker",
        "reach the red dot",
        "put a hand on the red ball",
        "move your hand to the red marker",
    )
    heldout_templates = ("go and touch that red sphere", "bring a hand to the red point")

    def _reset(self, model, data, rng):
        self.target = np.array([rng.uniform(*REACH_X), rng.uniform(*REACH_Y), rng.uniform(*REACH_Z)])
        set_mocap(model, data, "marker", self.target)
        self.hold = Hold(HOLD_STEPS)
        return self._say(rng)

    def near(self, data) -> bool:
        return any(np.linalg.norm(hand_pos(data, s) - self.target) < REACH_TOL for s in ("left", "right"))

    def check(self, model, data):
        return self.hold.update(self.near(data)), None

    def plan(self, model, data):
        return Waypoints(**{nearest_hand(self.target): self.target})

    def info(self):
        return {"target": self.target.tolist()}

    def shift(self, d):
        self.target = self.target + d


class PushToDisc(Task):
    name = "push_to_disc"
    axis = "spatial"
    max_steps = 100
    block = "block_red"
    templates = (
        "push the block onto the white disc",
        "slide the cube onto the white circle",
        "move the block onto the white target",
    )
    heldout_templates = ("shove the cube so it sits on the white disc", "get the block onto the white circle")

    def _reset(self, model, data, rng):
        for _ in range(1000):  # block and disc anywhere the arms can push between, any direction
            start = np.array([rng.uniform(0.26, 0.30), rng.uniform(-0.16, 0.16)])
            goal = start + np.array([rng.uniform(0.0, 0.12), rng.uniform(-0.14, 0.14)])
            if (
                np.linalg.norm(goal - start) >= 0.08
                and abs(goal[1]) <= 0.22
                and push_overreach(start, goal, BLOCK_HALF) <= 0
            ):
                break
        else:  # only MeanRNG's fixed draws get here: the blind baseline's guess
            start, goal = np.array([0.27, 0.0]), np.array([0.29, 0.09])
        set_free_body(model, data, self.block, (*start, TABLE_TOP + BLOCK_HALF))
        self.goal = np.array([*goal, TABLE_TOP])
        set_mocap(model, data, "goal", (*goal, TABLE_TOP + 0.001))
        self.skill = PushSkill(self.block, goal)
        self.hold = Hold(HOLD_STEPS)
        return self._say(rng)

    def on_disc(self, model, data) -> bool:
        b = body_pos(data, self.block)
        return bool(
            np.linalg.norm(b[:2] - self.goal[:2]) < DISC_TOL
            and body_speed(model, data, self.block) < REST_SPEED
        )

    def check(self, model, data):
        return self.hold.update(self.on_disc(model, data)), None

    def plan(self, model, data):
        return self.skill.plan(model, data)

    def info(self):
        return {"goal": self.goal.tolist()}

    def objects(self):
        return (self.block,)

    def shift(self, d):
        self.goal = self.goal + d
        self.skill.goal = self.goal[:2].copy()

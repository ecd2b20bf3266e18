"""The earlier tasks (reach, push, push_color, lift_box, walk_to), kept under their names for
compatibility. A sceptical review showed they can be passed without looking or listening (success at
one frame within 5 cm, goals always straight ahead, colour at chance): the task suite
(`sim/suites.py`) is what results are reported on.
"""

from __future__ import annotations

import numpy as np

from .base import (
    BLOCK_HALF,
    BOX_HALF,
    COLORS,
    PALM_HALF,
    PALM_HALF_HEIGHT,
    TABLE_TOP,
    Task,
    Waypoints,
    set_free_body,
    set_mocap,
)
from .base import hand_pos as _hand


def _advance(task: Task, hand: np.ndarray, target: np.ndarray, tol: float = 0.025) -> None:
    if np.linalg.norm(hand - target) < tol:
        task.phase += 1


class Reach(Task):
    name = "reach"
    max_steps = 50
    templates = (
        "touch the red marker with your {hand} hand",
        "reach the red dot with the {hand} hand",
        "use your {hand} hand to touch the red ball",
    )

    def _reset(self, model, data, rng):
        self.hand = str(rng.choice(["left", "right"]))
        sign = 1.0 if self.hand == "left" else -1.0  # the named hand may cross the midline a little
        self.target = np.array(
            [rng.uniform(0.26, 0.36), sign * rng.uniform(-0.06, 0.2), rng.uniform(0.80, 0.92)]
        )
        set_mocap(model, data, "marker", self.target)
        return self._say(rng, hand=self.hand)

    def success(self, model, data):
        return bool(np.linalg.norm(_hand(data, self.hand) - self.target) < 0.05)

    def plan(self, model, data):
        return Waypoints(**{self.hand: self.target})

    def info(self):
        return {"hand": self.hand, "target": self.target.tolist()}

    def slots(self):
        return {"hand": self.hand}

    def alternatives(self):
        return [{"hand": h} for h in ("left", "right")]

    def choose(self, hand: str) -> None:
        self.hand = hand

    def shift(self, d):
        self.target = self.target + d


class Push(Task):
    """Push the block forward with the fingertip face of the hand on its side into the goal disc."""

    name = "push"
    max_steps = 80
    block = "block_red"
    templates = (
        "push the block into the white circle",
        "slide the block onto the goal",
        "push the block forward onto the white target",
    )

    def _place_goal(self, model, data, rng, start):
        self.goal = start + np.array([rng.uniform(0.08, 0.12), 0.0, 0.0])
        set_mocap(model, data, "goal", (self.goal[0], self.goal[1], TABLE_TOP + 0.001))

    def _reset(self, model, data, rng):
        start = np.array([rng.uniform(0.27, 0.30), rng.uniform(-0.18, 0.18), TABLE_TOP + BLOCK_HALF])
        set_free_body(model, data, self.block, start)
        self._place_goal(model, data, rng, start)
        self.hand = "left" if start[1] >= 0 else "right"
        return self._say(rng)

    def _block(self, data):
        return data.body(self.block).xpos.copy()

    def in_goal(self, data, block) -> bool:
        return bool(np.linalg.norm(data.body(block).xpos[:2] - self.goal[:2]) < 0.05)

    def success(self, model, data):
        return self.in_goal(data, self.block)

    def plan(self, model, data):
        """Approach behind the block, lower, then push while tracking the block's lateral position;
        if the block slips off the fingertips, back off and approach again."""
        b, hand = self._block(data), _hand(data, self.hand)
        z = TABLE_TOP + PALM_HALF_HEIGHT + 0.004  # palm just clears the table top
        half = model.geom_size[model.body(self.block).geomadr[0]][0]  # randomised sizes differ
        reach = half + PALM_HALF[0]  # block centre to palm centre when the fingertips touch it
        behind = np.array([b[0] - reach - 0.02, b[1], z])
        if self.phase == 2 and abs(hand[1] - b[1]) > 0.015:
            self.phase = 0
        if self.phase < 2:
            target = behind + [0, 0, 0.08] if self.phase == 0 else behind
            _advance(self, hand, target)
            return Waypoints(**{self.hand: target})
        push_x = min(b[0] - reach + 0.02, self.goal[0] - reach + 0.005)
        return Waypoints(**{self.hand: np.array([push_x, b[1], z])})

    def info(self):
        return {"goal": self.goal.tolist()}

    def objects(self):
        return (self.block,)

    def shift(self, d):
        self.goal = self.goal + d


class PushColor(Push):
    """Three coloured blocks in a row; push the named one forward across the white line."""

    name = "push_color"
    max_steps = 80
    templates = (
        "push the {color} block forward past the white line",
        "slide the {color} cube onto the line",
        "move the {color} block forward to the white strip",
    )

    def _reset(self, model, data, rng):
        ys = np.array([-0.16, 0.0, 0.16]) + rng.uniform(-0.02, 0.02, size=3)
        order = rng.permutation(3)
        x = rng.uniform(0.27, 0.29)
        for k, i in enumerate(order):
            set_free_body(
                model,
                data,
                f"block_{COLORS[i]}",
                (x + rng.uniform(-0.01, 0.01), ys[k], TABLE_TOP + BLOCK_HALF),
            )
        self.starts = {
            c: data.qpos[model.jnt_qposadr[model.body(f"block_{c}").jntadr[0]] :][:3].copy() for c in COLORS
        }
        self.line_x = x + 0.11
        set_mocap(model, data, "line", (self.line_x, 0.0, TABLE_TOP + 0.001))
        color = COLORS[int(rng.integers(3))]
        self.middle_hand = str(rng.choice(["left", "right"]))  # for a block near the middle
        self.choose(color)
        return self._say(rng, color=self.color)

    def crossed(self, data, block) -> bool:
        return bool(data.body(block).xpos[0] > self.line_x - 0.03)

    def success(self, model, data):
        others = [f"block_{c}" for c in COLORS if c != self.color]
        return self.crossed(data, self.block) and not any(self.crossed(data, o) for o in others)

    def info(self):
        return {"color": self.color, "line_x": self.line_x}

    def slots(self):
        return {"color": self.color}

    def alternatives(self):
        return [{"color": c} for c in COLORS]

    def choose(self, color: str) -> None:
        self.color, self.block = color, f"block_{color}"
        y = self.starts[color][1]
        self.goal = np.array([self.line_x, y, 0.0])
        self.hand = "left" if y > 0.05 else ("right" if y < -0.05 else self.middle_hand)

    def objects(self):
        return tuple(f"block_{c}" for c in COLORS)

    def shift(self, d):
        self.goal = self.goal + d
        self.line_x += float(d[0])


class LiftBox(Task):
    """Squeeze the box between both palms and lift it 6 cm off the table."""

    name = "lift_box"
    max_steps = 90
    templates = (
        "lift the yellow box with both hands",
        "pick up the box using both hands",
        "raise the box off the table",
    )

    def _reset(self, model, data, rng):
        self.start = np.array([rng.uniform(0.33, 0.37), rng.uniform(-0.03, 0.03), TABLE_TOP + BOX_HALF[2]])
        yaw = rng.uniform(-0.1, 0.1)
        set_free_body(model, data, "box", self.start, (np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)))
        return self._say(rng)

    def success(self, model, data):
        return bool(data.body("box").xpos[2] - model.geom("box").size[2] > TABLE_TOP + 0.06)

    def objects(self):
        return ("box",)

    def shift(self, d):
        self.start = self.start + d

    def plan(self, model, data):
        c = data.body("box").xpos.copy()
        lh, rh = _hand(data, "left"), _hand(data, "right")
        box_half = model.geom("box").size  # randomised sizes differ from BOX_HALF
        side = box_half[1] + PALM_HALF[1]
        open_, squeeze = side + 0.06, side - 0.015
        phases = [
            (c + [0, open_, 0.10], c + [0, -open_, 0.10]),
            (c + [0, open_, 0.0], c + [0, -open_, 0.0]),
            (c + [0, squeeze, 0.0], c + [0, -squeeze, 0.0]),
        ]
        if self.phase < len(phases):
            lt, rt = phases[self.phase]
            if np.linalg.norm(lh - lt) < 0.03 and np.linalg.norm(rh - rt) < 0.03:
                self.phase += 1
                self._squeeze_steps = 0
            if self.phase == 2:
                self._squeeze_steps = getattr(self, "_squeeze_steps", 0) + 1
                if self._squeeze_steps > 4:
                    self.phase = 3
            return Waypoints(left=lt, right=rt)
        lift = np.array([self.start[0], self.start[1], TABLE_TOP + box_half[2] + 0.14])
        return Waypoints(left=lift + [0, squeeze, 0], right=lift + [0, -squeeze, 0])


class WalkTo(Task):
    """Walk (through the locomotion commands) to the orange floor marker."""

    name = "walk_to"
    scene = "floor"
    render_camera = "overview"
    max_steps = 80
    whole_body_ok = False
    templates = ("walk to the orange marker", "go stand on the orange circle", "walk over to the orange spot")

    def _reset(self, model, data, rng):
        dist, ang = rng.uniform(1.0, 1.8), rng.uniform(-0.45, 0.45)
        self.target = np.array([dist * np.cos(ang), dist * np.sin(ang), 0.002])
        set_mocap(model, data, "goal", self.target)
        return self._say(rng)

    def _pelvis(self, data):
        return data.body("pelvis").xpos.copy()

    def success(self, model, data):
        return bool(np.linalg.norm(self._pelvis(data)[:2] - self.target[:2]) < 0.2)

    def plan(self, model, data):
        p = self._pelvis(data)
        mat = data.body("pelvis").xmat.reshape(3, 3)
        yaw = np.arctan2(mat[1, 0], mat[0, 0])
        delta = self.target[:2] - p[:2]
        dist, bearing = np.linalg.norm(delta), np.arctan2(delta[1], delta[0]) - yaw
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        vx = np.clip(1.2 * dist, 0.0, 0.5) * max(0.0, np.cos(bearing))
        return Waypoints(base_cmd=np.array([vx, 0.0, np.clip(2.0 * bearing, -1.0, 1.0)]))


CLASSIC_TASKS = (Reach, Push, PushColor, LiftBox, WalkTo)

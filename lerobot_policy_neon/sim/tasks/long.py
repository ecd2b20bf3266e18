"""Long axis: two stages in order. Push the named block of three across the white line, then touch
the floating marker; success only when both are done in that order (the marker first fails), and
touching a block that was not named fails."""

from __future__ import annotations

import numpy as np

from .base import (
    COLORS,
    HOLD_STEPS,
    REACH_TOL,
    READY,
    TABLE_TOP,
    Hold,
    Task,
    Waypoints,
    body_pos,
    hand_pos,
    nearest_hand,
    set_mocap,
)
from .objects import Disturbance, place_row
from .skills import PushSkill

BLOCKS = tuple(f"block_{c}" for c in COLORS)
# where the expert aims the block's centre beyond the line (m): a clear margin, so a policy that
# pushes a little short of its demonstrations still crosses (aimed at 1.5 cm, the block stopped
# 0.9-1.4 cm past). push_object keeps 1.5 cm: with 4 cm its suite measured far lower
# (docs/benchmarks.md, 2026-12-20), cause not isolated.
PAST_LINE = 0.04


class PushThenTouch(Task):
    name = "push_then_touch"
    axis = "long"
    max_steps = 90
    templates = (
        "push the {color} block across the white line, then touch the marker",
        "first slide the {color} block over the line, then reach the marker",
        "move the {color} cube past the white strip and then touch the marker",
    )
    heldout_templates = ("after pushing the {color} block beyond the line, put a hand on the marker",)

    def _reset(self, model, data, rng):
        x0 = rng.uniform(0.26, 0.27)
        self.placed = place_row(model, data, rng, list(BLOCKS), (x0 - 0.005, x0 + 0.005))
        self.line_x = x0 + 0.05
        set_mocap(model, data, "line", (self.line_x, 0.0, TABLE_TOP + 0.001))
        # high enough that no hand passes it while pushing, anywhere across the workspace
        self.marker = np.array([rng.uniform(0.22, 0.32), rng.uniform(-0.25, 0.25), rng.uniform(0.93, 1.0)])
        set_mocap(model, data, "marker", self.marker)
        self.color = COLORS[int(rng.integers(len(COLORS)))]
        self._target_changed()
        return self._say(rng, color=self.color)

    @property
    def block(self) -> str:
        return f"block_{self.color}"

    def _target_changed(self) -> None:
        self.pushed = False  # stage 1 done (latched)
        self.push_hold, self.touch_hold, self.early = Hold(3), Hold(HOLD_STEPS), Hold(2)
        self.others = Disturbance(b for b in BLOCKS if b != self.block)
        self.skill = PushSkill(self.block, (self.line_x + PAST_LINE, self.placed[self.block][1]))

    def slots(self):
        return {"color": self.color}

    def alternatives(self):
        return [{"color": c} for c in COLORS]

    def choose(self, color: str) -> None:
        self.color = color
        self._target_changed()

    def executed(self, success, failure):
        if success:
            return self.slots()
        return next(({"color": c} for c in COLORS if failure and f"block_{c}" in failure), None)

    def _at_marker(self, data) -> bool:
        return any(np.linalg.norm(hand_pos(data, h) - self.marker) < REACH_TOL for h in ("left", "right"))

    def check(self, model, data):
        failure = self.others.check(model, data)
        if failure:
            return False, failure
        at_marker = self._at_marker(data)
        if not self.pushed:
            if self.early.update(at_marker):
                return False, "touched the marker before the push"
            self.pushed = self.push_hold.update(bool(body_pos(data, self.block)[0] > self.line_x))
            return False, None
        return self.touch_hold.update(at_marker), None

    def plan(self, model, data):
        if not self.pushed:
            return self.skill.plan(model, data)
        toucher, targets = nearest_hand(self.marker), {}
        for side in ("left", "right"):  # a hand low in the row goes straight up before it moves on
            hand = hand_pos(data, side)
            if hand[2] < READY[side][2] - 0.02:
                targets[side] = np.array([hand[0], hand[1], READY[side][2]])
        targets.setdefault(toucher, self.marker)
        return Waypoints(**targets)

    def info(self):
        return {"color": self.color, "line_x": self.line_x, "marker": self.marker.tolist()}

    def objects(self):
        return BLOCKS

    def shift(self, d):
        self.marker = self.marker + d
        self.line_x += float(d[0])

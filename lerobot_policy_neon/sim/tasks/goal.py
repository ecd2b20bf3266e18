"""Goal axis: one scene, three instructions that need different behaviour, and only the
instruction says which: reach the floating marker, push the block onto the disc, or rest a palm on
the can. Doing one of the others instead fails the episode.
"""

from __future__ import annotations

import numpy as np

from .base import (
    HOLD_STEPS,
    REACH_TOL,
    TABLE_TOP,
    Hold,
    Task,
    Waypoints,
    body_pos,
    hand_pos,
    nearest_hand,
    palm_contacts,
    set_free_body,
    set_mocap,
)
from .objects import TOUCH_STEPS, Disturbance
from .skills import PushSkill, TouchSkill, push_overreach
from .spatial import DISC_TOL, REST_SPEED

BLOCK, CAN = "block_blue", "can_yellow"
GOALS = {
    "marker": ("touch the red marker", "reach for the red ball", "put a hand on the red dot"),
    "push": ("push the blue block onto the white disc", "slide the blue cube onto the white circle"),
    "can": ("put your palm on the yellow can", "touch the top of the yellow can", "tap the yellow can"),
}
HELDOUT = {
    "marker": ("go and touch the floating red sphere",),
    "push": ("move the blue cube so it sits on the white disc",),
    "can": ("press down on the yellow cylinder",),
}


class TableGoal(Task):
    name = "table_goal"
    axis = "goal"
    max_steps = 60
    templates = tuple(t for ts in GOALS.values() for t in ts)
    heldout_templates = tuple(t for ts in HELDOUT.values() for t in ts)

    def _reset(self, model, data, rng):
        s = 1.0 if rng.uniform() < 0.5 else -1.0  # the block's side; the can and marker take the other
        for _ in range(1000):
            start = np.array([rng.uniform(0.26, 0.30), s * rng.uniform(0.06, 0.16)])
            goal = start + np.array([rng.uniform(0.0, 0.1), s * rng.uniform(-0.05, 0.12)])
            if np.linalg.norm(goal - start) >= 0.07 and push_overreach(start, goal, 0.025) <= 0:
                break
        else:  # MeanRNG (the blind baseline's fixed guess)
            start, goal = np.array([0.28, s * 0.11]), np.array([0.28, s * 0.19])
        set_free_body(model, data, BLOCK, (*start, TABLE_TOP + 0.025))
        self.disc = goal
        set_mocap(model, data, "goal", (*goal, TABLE_TOP + 0.001))
        self.can = np.array([rng.uniform(0.27, 0.32), -s * rng.uniform(0.08, 0.2), TABLE_TOP + 0.03])
        set_free_body(model, data, CAN, self.can)
        for _ in range(100):  # the marker floats on the can's side, well clear of the can
            self.marker = np.array(
                [rng.uniform(0.24, 0.34), -s * rng.uniform(0.04, 0.26), rng.uniform(0.9, 0.98)]
            )
            if np.linalg.norm(self.marker[:2] - self.can[:2]) > 0.1:
                break
        set_mocap(model, data, "marker", self.marker)
        self.goal_kind = list(GOALS)[int(rng.integers(len(GOALS)))]
        self._goal_changed()
        self.template = str(rng.choice(self._options()))
        return self.template

    def _options(self) -> tuple[str, ...]:
        return GOALS[self.goal_kind] if self.phrasing == "train" else HELDOUT[self.goal_kind]

    def instructions(self, slots, phrasing="train"):
        return list((HELDOUT if phrasing == "heldout" else GOALS)[slots["goal"]])

    def restate(self) -> str:
        """Another goal's phrasing at the same position in its list as the one drawn at reset."""
        for table in (GOALS, HELDOUT):
            for phrasings in table.values():
                if self.template in phrasings:
                    k = phrasings.index(self.template)
                    options = self._options()
                    self.template = options[k % len(options)]
                    return self.template
        return self.template

    def executed(self, success, failure):
        if success:
            return self.slots()
        for cue, goal in ((BLOCK, "push"), (CAN, "can"), ("marker", "marker")):
            if failure and cue in failure:
                return {"goal": goal}
        return None

    def _goal_changed(self) -> None:
        self.hold = Hold(TOUCH_STEPS if self.goal_kind == "can" else HOLD_STEPS)
        self.push = PushSkill(BLOCK, self.disc)
        self.touch = None
        untouched = [b for b, kind in ((BLOCK, "push"), (CAN, "can")) if kind != self.goal_kind]
        self.others = Disturbance(untouched)
        self.marker_hold = Hold(2)  # a hand that lingers at the marker has reached for it

    def slots(self):
        return {"goal": self.goal_kind}

    def alternatives(self):
        return [{"goal": g} for g in GOALS]

    def choose(self, goal: str) -> None:
        self.goal_kind = goal
        self._goal_changed()

    def _at_marker(self, data) -> bool:
        return any(np.linalg.norm(hand_pos(data, h) - self.marker) < REACH_TOL for h in ("left", "right"))

    def check(self, model, data):
        failure = self.others.check(model, data)
        at_marker = self._at_marker(data)
        if self.goal_kind != "marker" and self.marker_hold.update(at_marker):
            failure = failure or "reached the marker"
        if failure:
            return False, failure
        if self.goal_kind == "marker":
            ok = at_marker
        elif self.goal_kind == "push":
            b = body_pos(data, BLOCK)
            dof = model.jnt_dofadr[model.body(BLOCK).jntadr[0]]
            ok = (
                np.linalg.norm(b[:2] - self.disc) < DISC_TOL
                and np.linalg.norm(data.qvel[dof : dof + 3]) < REST_SPEED
            )
        else:
            ok = CAN in palm_contacts(model, data)
        return self.hold.update(bool(ok)), None

    def plan(self, model, data):
        if self.goal_kind == "marker":
            return Waypoints(**{nearest_hand(self.marker): self.marker})
        if self.goal_kind == "push":
            return self.push.plan(model, data)
        if self.touch is None:
            self.touch = TouchSkill(CAN, nearest_hand(body_pos(data, CAN)))
        return self.touch.plan(model, data)

    def info(self):
        return {"goal": self.goal_kind, "marker": self.marker.tolist(), "disc": self.disc.tolist()}

    def objects(self):
        return (BLOCK, CAN)

    def shift(self, d):
        self.marker = self.marker + d
        self.disc = self.disc + d[:2]
        self.push.goal = self.disc.copy()

"""Object axis: the instruction names one of four objects that differ by colour and shape; their
places are shuffled every episode, every one can be pushed, and touching a wrong one fails.

`touch_object`: rest a palm on the named object. `push_object`: push the named object ahead
across the white line.
"""

from __future__ import annotations

import numpy as np

from .base import (
    HOLD_STEPS,
    MOVED_TOL,
    TABLE_TOP,
    Hold,
    Task,
    body_pos,
    nearest_hand,
    object_half_height,
    palm_contacts,
    set_free_body,
    set_mocap,
)
from .skills import PushSkill, TouchSkill

OBJECTS = {
    "red block": "block_red",
    "green block": "block_green",
    "blue block": "block_blue",
    "yellow can": "can_yellow",
}
SLOTS_Y = (-0.21, -0.07, 0.07, 0.21)  # lanes across the table; a hand pushing ahead in one misses the next
TOUCH_STEPS = 3  # consecutive steps of palm contact that count as touching


def place_row(model, data, rng, names: list[str], x_range) -> dict[str, np.ndarray]:
    """Put `names` in shuffled lanes (jittered), resting on the table; returns their positions."""
    lanes = rng.permutation(len(SLOTS_Y))
    shift = rng.uniform(-0.015, 0.015)
    out = {}
    for lane, body in zip(lanes, names, strict=False):
        pos = np.array(
            [rng.uniform(*x_range), SLOTS_Y[lane] + shift, TABLE_TOP + object_half_height(model, body)]
        )
        set_free_body(model, data, body, pos)
        out[body] = pos
    return out


class Disturbance:
    """Fails an episode when the robot disturbs an object it was not asked to touch."""

    def __init__(self, bodies):
        self.bodies = tuple(bodies)
        self.start: dict[str, np.ndarray] | None = None

    def check(self, model, data) -> str | None:
        if self.start is None:  # the scene as the first control step finds it
            self.start = {b: body_pos(data, b)[:2] for b in self.bodies}
        touched = palm_contacts(model, data) & set(self.bodies)
        if touched:
            return f"touched {sorted(touched)[0]}"
        for b in self.bodies:
            if np.linalg.norm(body_pos(data, b)[:2] - self.start[b]) > MOVED_TOL:
                return f"moved {b}"
        return None


class _NamedObject(Task):
    axis = "object"

    def slots(self):
        return {"object": self.named}

    def alternatives(self):
        return [{"object": o} for o in OBJECTS]

    def choose(self, object: str) -> None:  # noqa: A002 - the slot's name
        self.named = object
        self._target_changed()

    def _target_changed(self) -> None:
        pass

    @property
    def body(self) -> str:
        return OBJECTS[self.named]

    def objects(self):
        return tuple(OBJECTS.values())

    def executed(self, success, failure):
        if success:
            return self.slots()
        body = (failure or " ").split(" ")[-1]
        return next(({"object": o} for o, b in OBJECTS.items() if b == body), None)

    def info(self):
        return {"object": self.named}


class TouchObject(_NamedObject):
    name = "touch_object"
    max_steps = 50
    templates = (
        "touch the {object}",
        "put your hand on the {object}",
        "tap the {object}",
        "place a palm on top of the {object}",
    )
    heldout_templates = ("press down on the {object}", "rest your hand on the {object}")

    def _reset(self, model, data, rng):
        self.placed = place_row(model, data, rng, list(OBJECTS.values()), (0.26, 0.32))
        self.named = list(OBJECTS)[int(rng.integers(len(OBJECTS)))]
        self._target_changed()
        return self._say(rng, object=self.named)

    def _target_changed(self):
        self.hold = Hold(TOUCH_STEPS)
        self.others = Disturbance(b for b in OBJECTS.values() if b != self.body)
        self.skill = TouchSkill(self.body, nearest_hand(self.placed[self.body]))

    def check(self, model, data):
        failure = self.others.check(model, data)
        return (not failure) and self.hold.update(self.body in palm_contacts(model, data)), failure

    def plan(self, model, data):
        return self.skill.plan(model, data)


class PushObject(_NamedObject):
    name = "push_object"
    max_steps = 60
    templates = (
        "push the {object} across the white line",
        "slide the {object} forward over the line",
        "move the {object} ahead past the white strip",
    )
    heldout_templates = (
        "shove the {object} beyond the white line",
        "nudge the {object} forward across the strip",
    )

    def _reset(self, model, data, rng):
        x0 = rng.uniform(0.26, 0.27)
        self.placed = place_row(model, data, rng, list(OBJECTS.values()), (x0 - 0.005, x0 + 0.005))
        self.line_x = x0 + 0.05
        set_mocap(model, data, "line", (self.line_x, 0.0, TABLE_TOP + 0.001))
        self.named = list(OBJECTS)[int(rng.integers(len(OBJECTS)))]
        self._target_changed()
        return self._say(rng, object=self.named)

    def _target_changed(self):
        self.hold = Hold(HOLD_STEPS)
        self.others = Disturbance(b for b in OBJECTS.values() if b != self.body)
        start = self.placed[self.body]
        self.skill = PushSkill(self.body, (self.line_x + 0.015, start[1]))

    def crossed(self, data) -> bool:
        return bool(body_pos(data, self.body)[0] > self.line_x)

    def check(self, model, data):
        failure = self.others.check(model, data)
        return (not failure) and self.hold.update(self.crossed(data)), failure

    def plan(self, model, data):
        return self.skill.plan(model, data)

    def info(self):
        return {"object": self.named, "line_x": self.line_x}

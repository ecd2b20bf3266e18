"""The task interface and what every task shares: scene constants, placement helpers, contacts,
holds, and the hooks the information-ablated baselines use.

A task places its scene at reset and returns the instruction; `check` runs once per control step
and returns (success, failure reason); `plan` gives the scripted expert hand waypoints (or base
commands) from the live scene. For the baselines (`sim/baselines.py`) a task also says what its
instruction could have named (`alternatives`, `choose`) and can place the scene a policy without
vision would have to assume (`reset(..., rng=MeanRNG())`: every continuous draw at its mean).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

TABLE_TOP = 0.75
BLOCK_HALF = 0.025
BOX_HALF = np.array([0.06, 0.1, 0.06])
PALM_HALF = np.array([0.045, 0.025, 0.035])  # the paddle hand (box) on each wrist, in g1.xml
PALM_HALF_HEIGHT = PALM_HALF[2]
PUSH_Z = TABLE_TOP + PALM_HALF_HEIGHT + 0.004  # palm centre height when it pushes along the table
# Objects a task does not use wait far behind the robot, out of every camera's view.
PARK = {
    "block_red": (-6.0, -0.5),
    "block_green": (-6.0, 0.0),
    "block_blue": (-6.0, 0.5),
    "can_yellow": (-6.0, 1.0),
    "box": (-6.5, 0.0),
}
HIDDEN = {"marker": (-6.0, 1.5, 0.02), "line": (-6.0, -1.5, 0.001), "goal": (-6.0, -1.0, 0.001)}
COLORS = ("red", "green", "blue")
# Ready pose for the hands before a task starts: in front of the robot, above the table.
READY = {"left": np.array([0.16, 0.22, 0.86]), "right": np.array([0.16, -0.22, 0.86])}
HOLD_STEPS = 5  # consecutive control steps a success condition must hold
REACH_TOL = 0.03  # hand centre to marker centre (m) that counts as touching the marker
MOVED_TOL = 0.02  # an object displaced more than this (m) has been disturbed


def set_free_body(model, data, body: str, pos, quat=(1, 0, 0, 0)) -> None:
    adr = model.jnt_qposadr[model.body(body).jntadr[0]]
    data.qpos[adr : adr + 3] = pos
    data.qpos[adr + 3 : adr + 7] = quat
    dof = model.jnt_dofadr[model.body(body).jntadr[0]]
    data.qvel[dof : dof + 6] = 0.0


def set_mocap(model, data, body: str, pos) -> None:
    data.mocap_pos[model.body(body).mocapid[0]] = pos


def hand_pos(data, side: str) -> np.ndarray:
    return data.site(f"{side}_hand").xpos.copy()


def body_pos(data, body: str) -> np.ndarray:
    return data.body(body).xpos.copy()


def body_speed(model, data, body: str) -> float:
    dof = model.jnt_dofadr[model.body(body).jntadr[0]]
    return float(np.linalg.norm(data.qvel[dof : dof + 3]))


def object_half_height(model, body: str) -> float:
    """Half height of a free object's geom (box: size[2]; cylinder: size[1]); randomised sizes differ."""
    g = model.body(body).geomadr[0]
    return float(model.geom_size[g][1] if model.geom_type[g] == 5 else model.geom_size[g][2])


def object_half_width(model, body: str) -> float:
    return float(model.geom_size[model.body(body).geomadr[0]][0])


def palm_contacts(model, data) -> set[str]:
    """Names of the bodies either palm touches now."""
    palms = {model.geom("left_palm").id, model.geom("right_palm").id}
    out = set()
    for i in range(data.ncon):
        c = data.contact[i]
        if c.geom1 in palms:
            out.add(model.body(model.geom_bodyid[c.geom2]).name)
        elif c.geom2 in palms:
            out.add(model.body(model.geom_bodyid[c.geom1]).name)
    return out


def nearest_hand(point) -> str:
    return "left" if point[1] >= 0 else "right"


class MeanRNG:
    """Stands in for the scene rng of a policy that cannot see: every continuous draw is the
    middle of its range; discrete draws take their first option (a fixed guess)."""

    def uniform(self, low=0.0, high=1.0, size=None):
        mid = (np.asarray(low, dtype=float) + np.asarray(high, dtype=float)) / 2
        return np.broadcast_to(mid, size).copy() if size is not None else float(mid)

    def normal(self, loc=0.0, scale=1.0, size=None):
        return np.full(size, float(loc)) if size is not None else float(loc)

    def choice(self, options, *args, **kwargs):
        return options[0]

    def integers(self, low, high=None, size=None):
        return 0 if high is None else int(low)

    def permutation(self, n):
        return np.arange(n)


@dataclass
class Waypoints:
    """Hand targets (world frame) for the expert; None keeps a hand at its ready pose. `yaw`
    turns a hand about the vertical (rad, relative to the pelvis) to push with a chosen face."""

    left: np.ndarray | None = None
    right: np.ndarray | None = None
    base_cmd: np.ndarray | None = None  # (vx, vy, yaw_rate) for locomotion tasks
    yaw: dict[str, float] = field(default_factory=dict)


class Hold:
    """Counts consecutive steps a condition holds; `done` once it held `steps` in a row."""

    def __init__(self, steps: int = HOLD_STEPS):
        self.steps, self.count = steps, 0

    def update(self, ok: bool) -> bool:
        self.count = self.count + 1 if ok else 0
        return self.done

    @property
    def done(self) -> bool:
        return self.count >= self.steps


class Task:
    name = ""
    axis = "classic"  # spatial | object | goal | long | loco | classic (the earlier tasks)
    scene = "table"
    render_camera = "table_view"  # what evaluation videos show (sim/env.py render)
    max_steps = 60
    whole_body_ok = True
    templates: tuple[str, ...] = ()  # phrasings recorded and trained on
    heldout_templates: tuple[str, ...] = ()  # phrasings only evaluation uses (phrasing="heldout")

    def reset(self, model, data, rng, phrasing: str = "train") -> str:
        """Place objects; return the instruction."""
        if self.scene == "table":
            for body, (x, y) in PARK.items():
                set_free_body(model, data, body, (x, y, object_half_height(model, body) + 0.001))
            for body, pos in HIDDEN.items():
                set_mocap(model, data, body, pos)
        self.phase = 0
        self.phrasing = phrasing
        return self._reset(model, data, rng)

    def _reset(self, model, data, rng) -> str:
        raise NotImplementedError

    def check(self, model, data) -> tuple[bool, str | None]:
        """Once per control step, after physics: (success, why the episode failed or None)."""
        return self.success(model, data), None

    def success(self, model, data) -> bool:
        raise NotImplementedError

    def plan(self, model, data) -> Waypoints:
        raise NotImplementedError

    def info(self) -> dict:
        return {}

    def slots(self) -> dict:
        """What the instruction names (e.g. {"color": "red"}): the meaning its phrasings share."""
        return {}

    def alternatives(self) -> list[dict]:
        """Every slot setting the instruction could have named in this scene (the true one included)."""
        return [self.slots()]

    def choose(self, **slots) -> None:
        """Plan as if the instruction had named `slots` (the language-blind baseline's copy)."""
        if slots:
            raise ValueError(f"task {self.name!r} names nothing; got {slots}")

    def instructions(self, slots: dict, phrasing: str = "train") -> list[str]:
        """Every phrasing of the instruction that names `slots`."""
        templates = self.heldout_templates if phrasing == "heldout" else self.templates
        return [t.format(**slots) for t in templates]

    def restate(self) -> str:
        """The instruction for the current slots in the template drawn at reset (after `choose`)."""
        return self.template.format(**self.slots())

    def executed(self, success: bool, failure: str | None) -> dict | None:
        """Which of `alternatives()` the robot carried out so far (None: none of them): the named one
        on success; the one a failure reveals (e.g. touching another object); else None."""
        return self.slots() if success else None

    def phrasings(self) -> tuple[str, ...]:
        if self.phrasing == "heldout":
            if not self.heldout_templates:
                raise ValueError(f"task {self.name!r} has no held-out phrasings")
            return self.heldout_templates
        if self.phrasing != "train":
            raise ValueError(f"phrasing={self.phrasing!r}; expected 'train' or 'heldout'")
        return self.templates

    def _say(self, rng, **kw) -> str:
        """Pick an instruction template (kept in `self.template` for provenance) and fill it."""
        options = self.phrasings()
        self.template = str(rng.choice(options))
        return self.template.format(**kw)

    def objects(self) -> tuple[str, ...]:
        """Free bodies the task uses (the others may be placed as distractors)."""
        return ()

    def shift(self, d: np.ndarray) -> None:
        """Move the task's targets with a workspace shift `d` (m, world frame)."""

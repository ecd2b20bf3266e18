"""Expert skills the suite tasks compose: push an object along the table to a point, touch an object
from above, walk the base to a pose. Each keeps its own phase and reads the live scene every step."""

from __future__ import annotations

import numpy as np

from .base import (
    PALM_HALF,
    PALM_HALF_HEIGHT,
    PUSH_Z,
    TABLE_TOP,
    Waypoints,
    body_pos,
    hand_pos,
    object_half_height,
    object_half_width,
)

LIFT = 0.08  # height above the push height at which a hand travels between pushes
STEER_MAX = np.radians(15)  # a push ahead may aim this far off straight to correct drift
# (y on the hand's own side, furthest x) of a palm at push height: see table_reach_x
REACH_AT_TABLE = (
    (-0.03, 0.0, 0.03, 0.06, 0.10, 0.15, 0.20, 0.25),
    (0.220, 0.251, 0.274, 0.290, 0.302, 0.305, 0.298, 0.278),
)
REACH_MARGIN = 0.025  # m kept from the edge of reach: near it the arm trades lateral accuracy for reach
PUSH_STEP = 0.012  # m the hand leads the contact point while pushing (sets the push speed)
TIP_FACE_MAX = np.radians(50)
TURNED, TURNED_MARGIN = (
    0.35,
    0.08,
)  # rad of hand yaw beyond which a push needs 8 cm more clearance  # push directions within this of straight ahead use the fingertips


def _yaw_of(data) -> float:
    m = data.body("pelvis").xmat.reshape(3, 3)
    return float(np.arctan2(m[1, 0], m[0, 0]))


def push_legs(start, goal, half: float) -> list[tuple[np.ndarray, str, float]]:
    """A push from `start` to `goal` (x, y) as axis-aligned legs: first sideways with the flat of
    the palm, then ahead with the fingertips (square faces push a cube predictably; a turned wrist
    does not). Each leg: (end point, direction sign along its axis, object centre to palm centre)."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    legs = []
    if abs(goal[1] - start[1]) > 0.015:
        r = half + PALM_HALF[1]
        legs.append((np.array([start[0], goal[1]]), float(np.sign(goal[1] - start[1])), r))
    legs.append((goal, 1.0, half + PALM_HALF[0]))
    return legs


def table_reach_x(y_own: float) -> float:
    """Furthest x (m) a palm reaches at push height, by its lateral position on its own side
    (y for the left hand, -y for the right): measured with the scripted expert, within 1 cm."""
    return float(np.interp(y_own, *REACH_AT_TABLE, left=0.15, right=REACH_AT_TABLE[1][-1]))


def push_overreach(start, goal, half: float) -> float:
    """How far (m) beyond the arm's reach at table height a push would have to take a hand (<= 0:
    every approach and end point of every leg is reachable)."""
    worst = -np.inf
    start = np.asarray(start, dtype=float)
    for end, _, r in push_legs(start, goal, half):
        u = (end - start) / max(np.linalg.norm(end - start), 1e-6)
        points = (start - u * (r + 0.02), end - u * r)
        side = 1.0 if np.mean([p[1] for p in points]) >= 0 else -1.0
        worst = max(worst, *(p[0] - table_reach_x(side * p[1]) + REACH_MARGIN for p in points))
        start = end
    return worst


class PushSkill:
    """Push `body` along the table until its centre is on `goal` (x, y), one axis-aligned leg at a
    time: sideways with the flat of the palm while it is off the goal's line, ahead with the
    fingertips while it is short of it (see `push_legs`). The hand goes up, over and down behind
    the object for every leg and whenever the object slips off the push line, and backs off once
    the object is there."""

    def __init__(self, body: str, goal, tol: float = 0.012):
        self.body, self.goal, self.tol = body, np.asarray(goal, dtype=float)[:2], tol
        self.phase, self.stalled, self.side, self.leg = 0, 0, "left", None

    def distance(self, data) -> float:
        return float(np.linalg.norm(self.goal - body_pos(data, self.body)[:2]))

    def _next_leg(self, b: np.ndarray) -> str | None:
        dx, dy = self.goal - b
        if abs(dy) > 1.5 * self.tol:
            return "side"
        return "ahead" if dx > self.tol else None

    def plan(self, model, data) -> Waypoints:
        b = body_pos(data, self.body)[:2]
        dx, dy = self.goal - b
        if self.phase == 0:
            self.leg, self.phase, self.stalled = self._next_leg(b), 1, 0
        if self.leg == "side" and (
            abs(dy) < 0.8 * self.tol or dy * self.u[1] < 0 if self.phase == 4 else False
        ):
            self.phase = 0  # level with the goal (or past it): the next leg starts afresh
            return self.plan(model, data)
        if self.leg == "ahead" and self.phase == 4 and dx < 0.5 * self.tol:
            self.leg, self.phase = None, 5
        half = object_half_width(model, self.body)
        if self.leg == "side":
            u, r = np.array([0.0, np.sign(dy)]), half + PALM_HALF[1]
        else:  # ahead, steering a little towards the goal's line, never back towards the robot
            ang = np.clip(np.arctan2(dy, max(dx, 0.02)), -STEER_MAX, STEER_MAX)
            u, r = np.array([np.cos(ang), np.sin(ang)]), half + PALM_HALF[0]
        self.u = u
        if self.phase == 1:  # each approach takes the hand on the side where it will stand
            self.side = "left" if (b - u * r)[1] >= 0 else "right"
        side = self.side
        hand = hand_pos(data, side)
        high = PUSH_Z + LIFT
        approach = b - u * (r + 0.02)
        self.stalled += 1
        if self.phase in (2, 3) and self.stalled > 15:  # cannot get there from here: start over
            self.phase, self.stalled = 1, 0
        if self.phase == 1:  # up from wherever the hand is
            target = np.array([hand[0], hand[1], high])
            if hand[2] > high - 0.02:
                self.phase, self.stalled = 2, 0
        if self.phase == 2:  # over the approach point
            target = np.array([*approach, high])
            if np.linalg.norm(hand[:2] - approach) < 0.025:
                self.phase, self.stalled = 3, 0
        if self.phase == 3:  # down behind the object (or as far down as the arm gets)
            target = np.array([*approach, PUSH_Z])
            if np.linalg.norm(hand - target) < 0.02 or self.stalled > 4:
                self.phase, self.stalled = 4, 0
        if self.phase == 4:  # push through the centre
            off = hand[:2] - b
            lateral = abs(u[0] * off[1] - u[1] * off[0])
            if lateral > 0.02 or -float(off @ u) < r - 0.025:
                self.phase, self.stalled = 1, 0
                return self.plan(model, data)
            left = abs(dy) if self.leg == "side" else dx
            target = np.array([*(b + u * (min(PUSH_STEP, 0.5 * max(left, 0.0)) - r)), PUSH_Z])
        if self.phase == 5:  # back off and wait; push again if the object ended off the goal
            if self._next_leg(b) is not None and self.distance(data) > 2 * self.tol:
                self.phase = 0
                return self.plan(model, data)
            target = np.array([*(b - u * (r + 0.04)), PUSH_Z + 0.03])
        return Waypoints(**{side: target})


class TouchSkill:
    """Put the palm of the nearer hand on top of `body`: over it, then down until it presses."""

    def __init__(self, body: str, side: str):
        self.body, self.side, self.phase = body, side, 0

    def plan(self, model, data) -> Waypoints:
        o = body_pos(data, self.body)
        top = o[2] + object_half_height(model, self.body)
        above = np.array([o[0], o[1], top + PALM_HALF_HEIGHT + 0.06])
        hand = hand_pos(data, self.side)
        if self.phase == 0 and np.linalg.norm(hand - above) < 0.02:
            self.phase = 1
        if self.phase == 0:
            return Waypoints(**{self.side: above})
        press = np.array([o[0], o[1], max(top + PALM_HALF_HEIGHT - 0.005, TABLE_TOP + PALM_HALF_HEIGHT)])
        return Waypoints(**{self.side: press})


def walk_command(data, goal_xy, goal_yaw: float = 0.0) -> np.ndarray:
    """(vx, vy, yaw rate) in the robot frame that drives the base to a pose (the planar base is a
    holonomic stand-in for a walking controller)."""
    p = body_pos(data, "pelvis")[:2]
    yaw = _yaw_of(data)
    c, s = np.cos(yaw), np.sin(yaw)
    e = np.asarray(goal_xy) - p
    ex, ey = c * e[0] + s * e[1], -s * e[0] + c * e[1]
    dyaw = (goal_yaw - yaw + np.pi) % (2 * np.pi) - np.pi
    speed = np.hypot(ex, ey)
    scale = min(1.0, 0.5 / max(speed * 1.5, 1e-6))
    return np.array([1.5 * ex * scale, 1.5 * ey * scale, np.clip(2.0 * dyaw, -1.0, 1.0)])


def base_error(data, goal_xy, goal_yaw: float = 0.0) -> tuple[float, float]:
    p = body_pos(data, "pelvis")[:2]
    dyaw = (goal_yaw - _yaw_of(data) + np.pi) % (2 * np.pi) - np.pi
    return float(np.linalg.norm(np.asarray(goal_xy) - p)), abs(float(dyaw))

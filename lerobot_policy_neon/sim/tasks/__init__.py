"""G1 sim tasks by name: the suite's tasks (spatial, object, goal, long, loco axes) and the earlier
five. Importing this needs numpy only (every LeRobot CLI imports the env config at start-up)."""

from __future__ import annotations

from .base import (
    BLOCK_HALF,
    BOX_HALF,
    COLORS,
    PALM_HALF,
    PALM_HALF_HEIGHT,
    PARK,
    READY,
    TABLE_TOP,
    MeanRNG,
    Task,
    Waypoints,
    set_free_body,
    set_mocap,
)
from .classic import CLASSIC_TASKS, LiftBox, Push, PushColor, Reach, WalkTo
from .goal import TableGoal
from .loco import WalkAndTouch
from .long import PushThenTouch
from .objects import PushObject, TouchObject
from .spatial import PushToDisc, ReachPoint

SUITE_TASKS = (ReachPoint, PushToDisc, TouchObject, PushObject, TableGoal, PushThenTouch, WalkAndTouch)
TASKS: dict[str, type[Task]] = {t.name: t for t in (*SUITE_TASKS, *CLASSIC_TASKS)}


def make_task(name: str) -> Task:
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; expected one of {sorted(TASKS)}")
    return TASKS[name]()


__all__ = [
    "BLOCK_HALF",
    "CLASSIC_TASKS",
    "SUITE_TASKS",
    "BOX_HALF",
    "COLORS",
    "PALM_HALF",
    "PALM_HALF_HEIGHT",
    "PARK",
    "READY",
    "TABLE_TOP",
    "TASKS",
    "LiftBox",
    "MeanRNG",
    "Push",
    "PushColor",
    "PushToDisc",
    "Reach",
    "ReachPoint",
    "Task",
    "WalkTo",
    "Waypoints",
    "make_task",
    "set_free_body",
    "set_mocap",
]

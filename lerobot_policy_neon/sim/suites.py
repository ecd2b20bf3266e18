"""The G1 task suite, grouped by what each task needs (as LIBERO groups spatial, object, goal and
long tasks): a policy that does not look fails the spatial tasks, one that does not listen is at
chance on the object, goal and long tasks. `g1_all` is every suite at once.

Numpy only: LeRobot CLIs import this (through the env config) at start-up.
"""

from __future__ import annotations

from .tasks import TASKS

SUITES: dict[str, tuple[str, ...]] = {
    "g1_spatial": ("reach_point", "push_to_disc"),
    "g1_object": ("touch_object", "push_object"),
    "g1_goal": ("table_goal",),
    "g1_long": ("push_then_touch",),
    "g1_loco": ("walk_and_touch",),
}
ALL = "g1_all"
LANGUAGE_AXES = ("object", "goal", "long")  # the instruction decides what to do


def suite_groups(name: str) -> dict[str, tuple[str, ...]]:
    """{suite: its tasks} for a suite name, `g1_all`, a single task name (its own group), or a
    comma-separated list of any of these (as LeRobot's Meta-World env takes)."""
    if "," in name:
        out: dict[str, tuple[str, ...]] = {}
        for part in name.split(","):
            out.update(suite_groups(part.strip()))
        return out
    if name == ALL:
        return dict(SUITES)
    if name in SUITES:
        return {name: SUITES[name]}
    if name in TASKS:
        return {name: (name,)}
    raise ValueError(
        f"{name!r} is neither a neon_g1 suite nor a task; suites: {[*SUITES, ALL]}, tasks: {sorted(TASKS)}"
    )


def suite_tasks(name: str) -> list[str]:
    return [t for tasks in suite_groups(name).values() for t in tasks]


def is_suite(name: str) -> bool:
    """True when `name` means several tasks (evaluated as {suite: {task id: env}})."""
    return name == ALL or name in SUITES or "," in name

"""What a policy without the information gets, per task: the suite's acceptance test.

For every task, on the same held-out seeds: the scripted expert (the ceiling), the blind expert
(instruction and joints, no camera), the language-blind expert (camera, no words), a policy that
holds still, and the chance level (1 / what the instruction could have named, on the language
axes). A task passes when the expert succeeds on >= 95%, and, on the spatial and loco axes, the blind
expert on <= 10%; on the object, goal and long axes, the language-blind expert on <= chance + 5
points; and holding still never succeeds. The earlier tasks are held to every rule that applies.
"""

from __future__ import annotations

import multiprocessing as mp

from tqdm import tqdm

from ..sim.suites import LANGUAGE_AXES
from ..sim.tasks import TASKS
from .intervals import wilson

KINDS = ("expert", "blind", "language_blind", "still")
EXPERT_MIN, BLIND_MAX, LANGUAGE_MARGIN = 0.95, 0.10, 0.05


def make_actor(kind: str, env, seed: int = 0):
    from ..sim.baselines import BlindExpert, LanguageBlindExpert, StillActor
    from ..sim.expert import ExpertActor

    if kind == "expert":
        return ExpertActor(env)
    if kind == "blind":
        return BlindExpert(env)
    if kind == "language_blind":
        return LanguageBlindExpert(env, seed)
    if kind == "still":
        return StillActor()
    raise ValueError(f"unknown baseline {kind!r}; expected one of {list(KINDS)}")


def chance_level(task: str) -> float | None:
    """1 / the number of things the instruction could name, for tasks whose instruction names one
    of several (the language axes and some earlier tasks); None for the others."""
    from ..sim.env import NeonG1Env

    env = NeonG1Env(task=task, cameras=())
    env.reset(seed=0)
    n = len(env.task_obj.alternatives())
    env.close()
    return 1.0 / n if n > 1 or TASKS[task].axis in LANGUAGE_AXES else None


def _run(args) -> tuple[str, str, list[bool], list[str]]:
    task, kind, seeds, control_mode = args
    from ..sim.env import NeonG1Env
    from ..sim.rollout import run_episode

    env = NeonG1Env(task=task, control_mode=control_mode, cameras=())
    actor = make_actor(kind, env, seed=seeds[0])
    episodes = [run_episode(env, actor, s) for s in seeds]
    env.close()
    return task, kind, [e.success for e in episodes], [e.failure for e in episodes]


def measure(
    tasks: list[str],
    episodes: int = 50,
    first_seed: int = 100_000,
    kinds=KINDS,
    control_mode: str = "arms_only",
    workers: int = 1,
    progress: bool = True,
) -> dict:
    """{task: {"axis", kind: fraction, "ci95": {kind: [lo, hi]}, "chance", "n", "failures", "accepted",
    "problems"}} on seeds first_seed ... first_seed + episodes - 1."""
    seeds = list(range(first_seed, first_seed + episodes))
    jobs = [(t, k, seeds, control_mode) for t in tasks for k in kinds]
    bar = tqdm(total=len(jobs), desc="suite baselines", unit="task x baseline", disable=not progress)
    results = []
    if workers > 1:
        with mp.get_context("spawn").Pool(workers) as pool:
            for r in pool.imap_unordered(_run, jobs):
                results.append(r)
                bar.update(1)
    else:
        for job in jobs:
            results.append(_run(job))
            bar.update(1)
    bar.close()
    out = {t: {"axis": TASKS[t].axis, "n": episodes, "ci95": {}, "failures": {}} for t in tasks}
    for task, kind, wins, failures in results:
        row = out[task]
        row[kind] = sum(wins) / len(wins)
        row["ci95"][kind] = [round(x, 3) for x in wilson(sum(wins), len(wins))]
        reasons = {}
        for f in failures:
            if f:
                reasons[f.split(" ")[0]] = reasons.get(f.split(" ")[0], 0) + 1
        row["failures"][kind] = reasons
    for task, row in out.items():
        chance = chance_level(task)
        row["chance"] = chance if chance is not None else row.get("still", 0.0)
        row["problems"] = problems(row)
        row["accepted"] = not row["problems"]
    return out


def problems(row: dict) -> list[str]:
    """Why a task's baselines do not meet the acceptance test (empty: accepted)."""
    out = []
    if "expert" in row and row["expert"] < EXPERT_MIN:
        out.append(f"expert {row['expert']:.0%} < {EXPERT_MIN:.0%}")
    earlier = row["axis"] == "classic"  # the earlier tasks claim both: they are held to both
    if (row["axis"] in ("spatial", "loco") or earlier) and "blind" in row and row["blind"] > BLIND_MAX:
        out.append(f"blind {row['blind']:.0%} > {BLIND_MAX:.0%}")
    if (row["axis"] in LANGUAGE_AXES or (earlier and row["chance"] > 0)) and "language_blind" in row:
        if row["language_blind"] > row["chance"] + LANGUAGE_MARGIN:
            out.append(f"language-blind {row['language_blind']:.0%} > chance {row['chance']:.0%} + 5 points")
    if row.get("still", 0.0) > 0:
        out.append(f"holding still succeeds {row['still']:.0%}")
    return out

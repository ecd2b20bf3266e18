"""Does a policy do what the instruction says? Closed-loop checks on one suite task.

On the same held-out seeds (same scenes): success with the recorded phrasings; success with
phrasings no recording uses (`heldout_templates`); counterfactual swaps, where the same scene's
instruction names another object or goal (success at the named one, and the follow rate: the share
of swaps whose executed target is the newly named one); and a nonsense instruction (what the
policy then does is recorded, not scored). Where every alternative names an object (the object and
long suites), `chose_named` splits listening from doing: the share of recorded-instruction episodes
whose first object engaged (a palm touched it, or it moved) is the named one, succeeded or not, and
`engaged_first` the same episodes as a confusion table (named -> first engaged -> episodes), which
says which names a policy tells apart. `heldout_executed` does the same for the unseen wordings
(held-out instruction -> what was carried out, or "nothing" -> episodes): which wording is misread,
and as what. The policy is fed as `lerobot-eval` feeds it
(evaluation/policy_actor.py); the episode loop is sim/rollout.py's.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from tqdm import tqdm

from .intervals import wilson

NONSENSE = "zorp the quibble twice"


class FirstEngaged:
    """`run_episode`'s on_step: the first of the task's objects a palm touches or that moves more
    than the tasks' MOVED_TOL from where the first control step found it (as `Disturbance` judges)."""

    def __init__(self):
        self.start: dict | None = None
        self.body: str | None = None

    def __call__(self, env, obs) -> None:
        from ..sim.tasks.base import MOVED_TOL, body_pos, palm_contacts

        if self.body is not None:
            return
        bodies = env.task_obj.objects()
        if self.start is None:
            self.start = {b: body_pos(env.data, b)[:2] for b in bodies}
            return
        touched = sorted(palm_contacts(env.model, env.data) & set(bodies))
        moved = [b for b in bodies if np.linalg.norm(body_pos(env.data, b)[:2] - self.start[b]) > MOVED_TOL]
        self.body = (touched or moved or [None])[0]


def object_of(task, body: str | None) -> dict | None:
    """The alternative that engaging `body` carries out (the task's own reading of a touch)."""
    return None if body is None else task.executed(False, f"touched {body}")


def names_objects(task) -> bool:
    """Does every alternative of the task name one of its objects?"""
    return sorted(map(str, task.alternatives())) == sorted(
        map(str, filter(None, (object_of(task, b) for b in task.objects())))
    )


def _swap(alternatives: list[dict], named: dict) -> dict:
    """The alternative after the named one (cyclic): every swap names something else."""
    i = alternatives.index(named)
    return alternatives[(i + 1) % len(alternatives)]


def language_report(actor, task: str, seeds: list[int], image_size: int = 128, progress: bool = True) -> dict:
    from ..sim.env import NeonG1Env, slot_label
    from ..sim.rollout import run_episode

    envs = {p: NeonG1Env(task=task, image_size=image_size, phrasing=p) for p in ("train", "heldout")}
    env = envs["train"]
    rec = {"success": [], "heldout_phrasing": [], "swap_success": [], "followed": [], "nonsense": []}
    heard: list[tuple[str, str]] = []  # (held-out instruction, what was carried out)
    env.reset(seed=seeds[0])
    if names_objects(env.task_obj):
        rec["engaged_first"] = []
    for seed in tqdm(seeds, desc=f"language {task}", disable=not progress, unit="scene"):
        first = FirstEngaged()
        rec["success"].append(run_episode(env, actor, seed, on_step=first).success)
        if "engaged_first" in rec:
            engaged = slot_label(object_of(env.task_obj, first.body)) or "none"
            rec["engaged_first"].append((slot_label(env.task_obj.slots()), engaged))
        held = run_episode(envs["heldout"], actor, seed)
        rec["heldout_phrasing"].append(held.success)
        heard.append((envs["heldout"].task_description, held.info.get("executed") or "nothing"))
        env.reset(seed=seed)
        named = env.task_obj.slots()
        other = _swap(env.task_obj.alternatives(), named)
        swapped = run_episode(env, actor, seed, options={"slots": other})
        rec["swap_success"].append(swapped.success)
        rec["followed"].append(swapped.info.get("executed") == slot_label(other))
        odd = run_episode(env, actor, seed, options={"instruction": NONSENSE})
        did = odd.info.get("executed")
        rec["nonsense"].append(
            "nothing" if did is None else ("the scene's own" if did == slot_label(named) else "another")
        )
    for e in envs.values():
        e.close()
    n = len(seeds)
    out = {k: sum(v) / n for k, v in rec.items() if k not in ("nonsense", "engaged_first")}
    if "engaged_first" in rec:
        pairs = rec["engaged_first"]
        out["chose_named"] = sum(named == engaged for named, engaged in pairs) / n
        out["engaged_first"] = confusion((named, engaged, 1) for named, engaged in pairs)
    out["heldout_executed"] = confusion((wording, did, 1) for wording, did in heard)
    out["follow_rate"] = out.pop("followed")
    out["nonsense"] = {k: rec["nonsense"].count(k) / n for k in ("nothing", "the scene's own", "another")}
    out["episodes"] = n
    return out


def wording_report(
    actor, task: str, seeds: list[int], wordings: list[str], image_size: int = 128, progress: bool = True
) -> dict:
    """Each wording in place of the instruction, in every scene: what was carried out (a goal, or
    "nothing") -> episodes. Changing one word of an unseen wording at a time says which word a
    policy reads (e.g. does "cylinder" alone turn it to the can, or only "yellow")."""
    from ..sim.env import NeonG1Env
    from ..sim.rollout import run_episode

    env = NeonG1Env(task=task, image_size=image_size)
    rows = []
    for wording in wordings:
        for seed in tqdm(seeds, desc=f"wording {wording!r}", disable=not progress, unit="scene"):
            done = run_episode(env, actor, seed, options={"instruction": wording})
            rows.append((wording, done.info.get("executed") or "nothing", 1))
    env.close()
    return {"wordings": confusion(rows), "episodes": len(seeds)}


def confusion(counted: Iterable[tuple[str, str, int]]) -> dict[str, dict[str, int]]:
    """(named, engaged, episodes) rows -> {named: {engaged: episodes}}, summed and sorted."""
    counts: dict[str, dict[str, int]] = {}
    for named, engaged, k in counted:
        row = counts.setdefault(named, {})
        row[engaged] = row.get(engaged, 0) + k
    return {n: dict(sorted(r.items())) for n, r in sorted(counts.items())}


def pool_training_seeds(reports: list[dict]) -> dict:
    """One task's language reports from policies trained with different seeds (same scenes), as one:
    each rate is the mean over seeds, `success_per_seed` keeps each run's, and `success_ci95` is the
    Wilson interval of the pooled episodes (seeds x scenes): the spread a single run hides."""
    if not reports:
        raise ValueError("pool_training_seeds needs at least one report")
    if len({r["episodes"] for r in reports}) != 1:
        raise ValueError(f"reports cover different scene counts: {[r['episodes'] for r in reports]}")
    n, seeds = reports[0]["episodes"], len(reports)
    rates = [k for k, v in reports[0].items() if isinstance(v, float)]
    out = {k: sum(r[k] for r in reports) / seeds for k in rates}
    out["nonsense"] = {k: sum(r["nonsense"][k] for r in reports) / seeds for k in reports[0]["nonsense"]}
    out["success_per_seed"] = [r["success"] for r in reports]
    for table in ("engaged_first", "heldout_executed"):  # episodes add up over seeds
        if all(table in r for r in reports):
            rows = (row for r in reports for row in r[table].items())
            out[table] = confusion((key, e, k) for key, row in rows for e, k in row.items())
    wins = round(sum(r["success"] * n for r in reports))
    out["success_ci95"] = [round(x, 3) for x in wilson(wins, n * seeds)]
    out["episodes"], out["seeds"] = n, seeds
    return out

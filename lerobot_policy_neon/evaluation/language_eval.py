"""Does a policy do what the instruction says? Closed-loop checks on one suite task.

On the same held-out seeds (same scenes): success with the recorded phrasings; success with
phrasings no recording uses (`heldout_templates`); counterfactual swaps, where the same scene's
instruction names another object or goal (success at the named one, and the follow rate: the share
of swaps whose executed target is the newly named one); and a nonsense instruction (what the
policy then does is recorded, not scored). The policy is fed as `lerobot-eval` feeds it
(evaluation/policy_actor.py); the episode loop is sim/rollout.py's.
"""

from __future__ import annotations

from tqdm import tqdm

NONSENSE = "zorp the quibble twice"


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
    for seed in tqdm(seeds, desc=f"language {task}", disable=not progress, unit="scene"):
        rec["success"].append(run_episode(env, actor, seed).success)
        rec["heldout_phrasing"].append(run_episode(envs["heldout"], actor, seed).success)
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
    out = {k: sum(v) / n for k, v in rec.items() if k != "nonsense"}
    out["follow_rate"] = out.pop("followed")
    out["nonsense"] = {k: rec["nonsense"].count(k) / n for k in ("nothing", "the scene's own", "another")}
    out["episodes"] = n
    return out

"""Other phrasings of the same instruction, so a policy learns the meaning and not the wording.

A dataset recorded in the sim (`neon sim record`, `neon synth generate`) says in
`meta/provenance.jsonl` which task and which slots (the object, colour or goal named) each
episode's instruction has; every training phrasing of that task filled with those slots means the
same. Training swaps a sample's instruction for one of them with `--policy.paraphrase_prob`
(NeonPolicy). Held-out phrasings (`--env.phrasing=heldout`) never enter this table. A dataset
without provenance (e.g. recorded on the real robot) gets no swaps.
"""

from __future__ import annotations

from pathlib import Path


def phrasing_groups(root: str | Path) -> dict[str, list[str]]:
    """{instruction: [the other training phrasings of its meaning]} for a dataset's instructions."""
    from ..sim.tasks import TASKS, make_task
    from .provenance import read_provenance

    out: dict[str, list[str]] = {}
    for p in read_provenance(root):
        task, slots, said = p.get("task"), p.get("slots"), p.get("instruction")
        if task not in TASKS or slots is None or said in out:
            continue
        same = make_task(task).instructions(slots)
        if said in same:
            out[said] = [s for s in dict.fromkeys(same) if s != said]
    return out

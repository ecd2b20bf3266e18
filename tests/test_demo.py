"""`make demo`'s job at a toy budget: every stage runs through the real CLIs and the report names
the per-task success beside the baselines and the two instruction videos. (The full demo's
figures are in README and docs/benchmarks.md; this checks the path, not the learning.)"""

import json
from pathlib import Path

import pytest
from conftest import NO_CPU_WEIGHTS, have_pretrained_cpu_weights

from lerobot_policy_neon.demo import TASKS, run_demo


@pytest.mark.slow
@pytest.mark.skipif(not have_pretrained_cpu_weights(), reason=NO_CPU_WEIGHTS)
def test_demo_runs_end_to_end_at_a_toy_budget(tmp_path, capsys):
    assert run_demo(str(tmp_path), steps=2, scenes=1, eval_episodes=1) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(report["tasks"]) == set(TASKS)
    for row in report["tasks"].values():
        assert {"neon", "expert", "blind", "language_blind", "chance"} <= set(row)
        assert row["expert"] == 1.0  # one seed, the scripted expert: the ceiling holds
    runs = report["two_instructions"]
    assert len(runs) == 2 and runs[0]["instruction"] != runs[1]["instruction"]
    for run in runs:
        assert run["video"].endswith(".mp4") and Path(run["video"]).stat().st_size > 0

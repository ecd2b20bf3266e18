"""`benchmarks/peers.py --quick`: each method trains one policy on a whole suite with the real
lerobot-train and is evaluated on every task of it with the real lerobot-eval; the figures are those
of the episodes lerobot-eval wrote; the suite's baselines stand beside them; and a second run keeps
every finished cell instead of training again (the full benchmark runs for hours, in pieces)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from conftest import NO_CPU_WEIGHTS, have_pretrained_cpu_weights
from helpers import run_process

from lerobot_policy_neon.evaluation.intervals import wilson

ROOT = Path(__file__).resolve().parents[1]
SUITE = "g1_spatial"  # two tasks; the object/goal/long suites take the same path through the script
# neon_flow is neon_golf plus --policy.head_type=flow (test_sim_e2e trains and evaluates it through
# the same CLIs); diffusion and smolvla differ from act only in their rows of arguments.
METHODS = ["neon_golf", "act"]


def _peers(work: Path):
    cmd = [sys.executable, str(ROOT / "benchmarks" / "peers.py"), "--quick", "--suites", SUITE]
    proc = run_process([*cmd, "--work", str(work), "--methods", *METHODS])
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout, json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.skipif(not have_pretrained_cpu_weights(), reason=NO_CPU_WEIGHTS)
def test_peers_quick_trains_each_method_on_the_suite_and_resumes(tmp_path):
    printed, report = _peers(tmp_path)
    assert set(report["act_lr_sweep"]) == {report["act_lr"]} == {"act_lr1e-05"}  # --quick: one value
    rows = report["results"]["steps"][SUITE]
    assert sorted(rows) == ["act", "neon_golf"]
    for name, r in rows.items():
        assert set(r["per_task"]) == {"reach_point", "push_to_disc"}, name
        cell = next(
            (tmp_path / "cells" / SUITE / (report["act_lr"] if name == "act" else name)).glob("steps_*.json")
        )
        wins = [w for s in json.loads(cell.read_text())["successes"].values() for w in s]
        assert len(wins) == r["episodes"] == 4, name  # 2 held-out episodes of each task
        assert r["success"] == pytest.approx(sum(wins) / len(wins), abs=1e-3)
        assert r["ci95"] == [round(x, 3) for x in wilson(sum(wins), len(wins))]
    assert report["results"]["steps"][SUITE]["neon_golf"]["steps"] == 2
    # Neon trains the decoder only; its frozen backbone is not counted as trainable
    golf, act = report["results"]["steps"][SUITE]["neon_golf"], report["results"]["steps"][SUITE]["act"]
    assert golf["trainable_params"] < act["trainable_params"]
    base = report["baselines"][SUITE]
    assert all(base[t]["expert"] >= 0.5 and base[t]["still"] == 0.0 for t in ("reach_point", "push_to_disc"))
    assert "baseline: blind" in printed and "who had what" in printed
    cells = sorted((tmp_path / "cells").rglob("*.json"))

    printed_again, again = _peers(tmp_path)
    assert "cell {" not in printed_again and "calibration" not in printed_again  # nothing trained again
    assert printed_again.count("kept ") >= len(cells)
    assert again["results"] == report["results"]
    assert sorted((tmp_path / "cells").rglob("*.json")) == cells

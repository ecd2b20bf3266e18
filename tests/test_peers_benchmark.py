"""`benchmarks/peers.py --quick`: every peer trains with the real lerobot-train, evaluates with the
real lerobot-eval in the G1 sim, and lands in the table (who wins is not asserted)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from conftest import NO_CPU_WEIGHTS, have_pretrained_cpu_weights
from helpers import run_process

from lerobot_policy_neon.evaluation.intervals import wilson

ROOT = Path(__file__).resolve().parents[1]
# neon_flow is neon_golf plus --policy.head_type=flow, which test_sim_e2e trains and evaluates through the
# same CLIs; diffusion differs from act only in its row of arguments. Leaving both out saves three
# minutes of the suite.
METHODS = ["neon_golf", "act", "smolvla"]


@pytest.mark.slow
@pytest.mark.skipif(not have_pretrained_cpu_weights(), reason=NO_CPU_WEIGHTS)
def test_peers_quick_runs_every_method_end_to_end(tmp_path):
    proc = run_process(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "peers.py"),
            "--quick",
            "--work",
            str(tmp_path),
            "--methods",
            *METHODS,
        ]
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    rows = report["results"]["steps"]
    assert sorted(rows) == sorted(METHODS)
    for name, per_task in rows.items():
        r = per_task["reach"]
        assert r["steps"] == 2 and r["episodes"] == 2, name
        # the figures are those of the episodes lerobot-eval wrote, and the interval is theirs
        info = json.loads((tmp_path / "reach" / name / "s2" / "eval" / "eval_info.json").read_text())
        wins = [bool(x) for g in info["per_task"] for x in g["metrics"]["successes"]]
        assert r["pc_success"] == pytest.approx(100 * sum(wins) / len(wins)), name
        assert r["ci95"] == [round(100 * x, 1) for x in wilson(sum(wins), len(wins))], name
        assert r["trainable_params"] > 0 and r["ms_per_action"] > 0 and r["s_per_step"] > 0, name
        assert (tmp_path / "reach" / name / "s2" / "eval" / "eval_info.json").is_file()
    # Neon trains the decoder only; its frozen backbone is not counted as trainable
    assert rows["neon_golf"]["reach"]["trainable_params"] < rows["act"]["reach"]["trainable_params"]
    assert "act none (ResNet-18 from scratch)" in proc.stdout

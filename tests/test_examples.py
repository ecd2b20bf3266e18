"""Every example in examples/ runs as written (tiny twin settings), chained the way a user would."""

import sys
from pathlib import Path

import pytest
from helpers import run_process

pytestmark = pytest.mark.slow
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(script: str, *args: str) -> str:
    proc = run_process([sys.executable, str(EXAMPLES / script), *args])
    assert proc.returncode == 0, f"{script} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
    return proc.stdout


def test_examples_run_as_written(tmp_path):
    out = tmp_path / "sim"
    printed = run("train_and_eval_in_sim.py", f"--out={out}", "--steps=2", "--eval-episodes=1")
    assert "success:" in printed
    ckpt = out / "train" / "checkpoints" / "last" / "pretrained_model"
    run(
        "open_loop_plot.py",
        f"--policy.path={ckpt}",
        f"--dataset.root={out / 'data'}",
        f"--out={tmp_path / 'ol'}",
    )
    assert list((tmp_path / "ol").glob("*.png"))
    printed = run("serve_and_client.py", f"--policy.path={ckpt}", "--steps=20")
    assert "client errors=0" in printed
    printed = run("groot_export.py", f"--dataset.root={out / 'data'}", f"--out={tmp_path / 'groot'}")
    assert "0 errors" in printed and "keeps every state/action value: True" in printed

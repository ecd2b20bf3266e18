"""The subprocess helper runs a pyarrow teardown abort again once, and nothing else."""

import sys

from helpers import TEARDOWN_ABORT, run_process

ABORT_ONCE = f"""
import os, pathlib, signal, sys
marker = pathlib.Path(sys.argv[1])
print("work done")
if not marker.exists() or sys.argv[2] == "always":
    marker.touch()
    sys.stderr.write({TEARDOWN_ABORT!r} + "\\n"); sys.stderr.flush()
    os.kill(os.getpid(), signal.SIGABRT)
"""


def test_a_teardown_abort_runs_again_once(tmp_path):
    proc = run_process([sys.executable, "-c", ABORT_ONCE, str(tmp_path / "once"), "once"])
    assert proc.returncode == 0 and "work done" in proc.stdout


def test_a_second_abort_or_another_failure_stays_a_failure(tmp_path):
    proc = run_process([sys.executable, "-c", ABORT_ONCE, str(tmp_path / "always"), "always"])
    assert proc.returncode < 0
    proc = run_process([sys.executable, "-c", "import sys; sys.exit(3)"])
    assert proc.returncode == 3

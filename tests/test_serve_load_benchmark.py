"""`benchmarks/serve_load.py --quick`: `neon serve` in its own process answers every payload and both
load phases without an error, and the report carries the overhead split the README quotes."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from conftest import NO_CPU_WEIGHTS, have_pretrained_cpu_weights
from helpers import run_process

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.skipif(not have_pretrained_cpu_weights(), reason=NO_CPU_WEIGHTS)
def test_serve_load_quick_reports_overhead_for_every_payload():
    proc = run_process([sys.executable, str(ROOT / "benchmarks" / "serve_load.py"), "--quick"], timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    for variant in ("jpeg", "raw", "jpeg_noise", "jpeg_httpx"):
        overhead = report[f"{variant}_server_overhead_ms_p50"]
        inside = sum(report[f"{variant}_overhead_{p}_ms_p50"] for p in ("read", "decode", "queue", "encode"))
        # the overhead excludes the model time and includes what the server itself spends
        assert 0 < inside < overhead < report[f"{variant}_round_trip_ms_p50"]
    for phase in ("unbatched", "batched"):
        assert report[f"{phase}_requests"] > 0 and report[f"{phase}_errors"] == 0

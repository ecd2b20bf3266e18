"""`benchmarks/language.py --quick`: the CNN and the tiny video-language twins go through the same
language benchmark (record with every instruction, cache where it applies, the real lerobot-train,
closed-loop language report beside the baselines). The path, not the learning, is checked."""

import json
import sys
from pathlib import Path

import pytest
from helpers import run_process

ROOT = Path(__file__).resolve().parents[1]
FAMILIES = ("tiny:torchvision", "tiny:qwen2_5_vl", "tiny:smolvlm")


@pytest.mark.slow
def test_language_quick_covers_each_family_with_its_baselines(tmp_path):
    cmd = [sys.executable, str(ROOT / "benchmarks" / "language.py"), "--quick", "--out", str(tmp_path)]
    proc = run_process(cmd)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    expected = {f"{task}/{family}" for task in ("touch_object", "push_object") for family in FAMILIES}
    assert set(report["tasks"]) == expected
    for row in report["tasks"].values():
        assert set(row) == {
            "success",
            "heldout_phrasing",
            "follow_rate",
            "chose_named",
            "expert",
            "language_blind",
            "chance",
        }
        assert row["expert"] == 1.0 and row["chance"] == 0.25
    assert set(report["train_minutes_per_suite"]) == {f"g1_object/{f}" for f in FAMILIES}
    assert "| nonsense: nothing / own / another |" in proc.stdout
    assert "touch_object/tiny:torchvision: held-out wording -> carried out (episodes): " in proc.stdout


def test_a_kept_recording_is_reused_only_with_the_sim_code_it_was_made_with(tmp_path, monkeypatch):
    import importlib.util

    spec = importlib.util.spec_from_file_location("language_bench", ROOT / "benchmarks" / "language.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    stamp = bench.recording_stamp(300)
    assert not bench.kept_recording_is_current(tmp_path, stamp)  # no stamp: an older or broken recording
    (tmp_path / "recorded_with.json").write_text(json.dumps(stamp))
    assert bench.kept_recording_is_current(tmp_path, stamp)
    assert not bench.kept_recording_is_current(tmp_path, bench.recording_stamp(100))
    sim = tmp_path / "repo" / "lerobot_policy_neon" / "sim"  # the same files, one expert line changed
    for src in (ROOT / "lerobot_policy_neon" / "sim").rglob("*.py"):
        dst = sim / src.relative_to(ROOT / "lerobot_policy_neon" / "sim")
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(src.read_bytes())
    monkeypatch.setattr(bench, "ROOT", tmp_path / "repo")
    assert bench.recording_stamp(300) == stamp
    long_task = sim / "tasks" / "long.py"
    long_task.write_text(long_task.read_text().replace("PAST_LINE = ", "PAST_LINE = 0.001 + "))
    assert bench.recording_stamp(300) != stamp

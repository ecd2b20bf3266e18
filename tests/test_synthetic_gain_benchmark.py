"""`benchmarks/synthetic_gain.py --quick`: seed demos, two synthetic video sets (the seen task in
new variations, a task no seed demo shows), the IDM labelling them from frames alone, the physics
filter, every line trained with the preset's decoder recipe and rolled out beside the expert, blind and still baselines; a rerun
resumes from its stages instead of recomputing."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from helpers import run_process

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_synthetic_gain_quick_runs_every_line_and_resumes(tmp_path):
    cmd = [sys.executable, str(ROOT / "benchmarks" / "synthetic_gain.py"), "--quick", "--train-all"]
    cmd += ["--preset", str(ROOT / "configs" / "cpu_language.json")]
    cmd += ["--work", str(tmp_path)]
    report = json.loads(run_process(cmd, timeout=600).stdout.strip().splitlines()[-1])

    assert set(report["video_only"]) == {"seed_only", "synthetic", "synthetic_with_states", "oracle"}
    new = report["new_behaviour"]
    assert new["task"] == "touch_object" and {
        "seed_only",
        "synthetic",
        "synthetic_unfiltered",
        "oracle",
    } <= set(new)
    for which in ("seen", "new"):  # the rollout envs are the real tasks: the expert passes, holding still not
        base = report["baselines"][which]
        assert set(base) == {"expert", "blind", "language_blind", "still"}
        assert base["expert"] == 1.0 and base["still"] == 0.0
    assert report["chance"] == {"seen": 0.25, "new": 0.25}  # push_object, touch_object: one of four named
    assert new["synthetic_pooled"]["success"] == new["synthetic"]  # --quick trains one seed
    for name in ("seen_video", "seen_states", "new_video"):
        filt = json.loads((tmp_path / f"{name}_filter.json").read_text())
        assert filt["accepted"] + sum(filt["reasons"].values()) == filt["episodes"] == 3
        assert report["filter_yield"][name] == round(filt["accepted"] / 3, 3)
    assert set(report["idm_mae_rad"]) == {"arms", "locomotion"}
    # the video-only labels were made without the states: the IDM's own state estimate is scored
    assert json.loads((tmp_path / "new_video_labels.json").read_text())["state_mae_by_group"]
    assert not json.loads((tmp_path / "seen_states_labels.json").read_text())["state_mae_by_group"]

    results = sorted((tmp_path / "results").glob("*.json"))
    lines = [json.loads(p.read_text()) for p in results if not p.name.startswith("baselines_")]
    assert len(lines) == 7 and all(
        p.name.endswith("_cpu_language_seed0.json") for p in results if "steps" in p.name
    )
    for line in lines:  # every policy line's config carries the preset's decoder recipe, at --quick's steps
        assert line["recipe"]["hidden_dim"] == 256 and line["recipe"]["hide_words_prob"] == 0.3
        assert line["recipe"]["scheduler_decay_steps"] == line["steps"] == 5
    stamps = {p: p.stat().st_mtime_ns for p in results}
    again = run_process(cmd, timeout=600).stdout.strip().splitlines()[-1]
    assert json.loads(again) == report
    assert {p: p.stat().st_mtime_ns for p in results} == stamps  # nothing trained or rolled out twice

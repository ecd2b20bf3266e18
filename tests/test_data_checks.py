"""`neon data check`: every check fails on a planted defect, naming the episode and key."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import run_cli

from lerobot_policy_neon.data.checks import check_dataset
from lerobot_policy_neon.data.layout import EpisodeVideo
from lerobot_policy_neon.groot.video import write_episode_video


def _copy_v2(src: Path, dst: Path) -> Path:
    shutil.copytree(src / "meta", dst / "meta")
    shutil.copytree(src / "data", dst / "data")
    shutil.copytree(src / "videos", dst / "videos", copy_function=lambda s, d: Path(d).symlink_to(s))
    return dst


def _edit_episode(root: Path, ep: int, fn) -> None:
    path = root / f"data/chunk-000/episode_{ep:06d}.parquet"
    fn(df := pd.read_parquet(path))
    df.to_parquet(path)


def _edit_json(path: Path, fn) -> None:
    data = json.loads(path.read_text())
    fn(data)
    path.write_text(json.dumps(data))


def _errors(root, **kw) -> list[tuple]:
    report = check_dataset(root, progress=False, **kw)
    return [(f["check"], f["episode"], f["key"]) for f in report["findings"] if f["severity"] == "error"]


def _set_action(df, fn):
    a, s = np.stack(df["action"].to_numpy()), np.stack(df["observation.state"].to_numpy())
    df["action"] = list(fn(a, s))


def plant_nan(root):
    def fn(df):
        _set_action(df, lambda a, s: np.where(np.arange(len(a))[:, None] == 7, np.nan, a))

    _edit_episode(root, 2, fn)
    return ("finite", 2, "action")


def plant_length(root):
    lines = (root / "meta/episodes.jsonl").read_text().splitlines()
    ep = json.loads(lines[1])
    ep["length"] += 5
    lines[1] = json.dumps(ep)
    (root / "meta/episodes.jsonl").write_text("\n".join(lines) + "\n")
    return ("lengths", 1, "length")


def plant_task(root):
    _edit_episode(root, 3, lambda df: df.__setitem__("task_index", 42))
    return ("tasks", 3, "task_index")


def plant_width(root):
    _edit_episode(root, 0, lambda df: df.__setitem__("action", [list(v)[:40] for v in df["action"]]))
    return ("widths", 0, "action")


def plant_modality(root):
    _edit_json(root / "meta/modality.json", lambda m: m["action"]["waist"].__setitem__("end", 50))
    return ("modality", None, "action.waist")


def plant_timestamps(root):
    def fn(df):
        ts = df["timestamp"].to_numpy().copy()
        ts[200:] += 0.02
        df["timestamp"] = ts

    _edit_episode(root, 4, fn)
    return ("timestamps", 4, "timestamp")


def plant_video_frames(root):
    path = root / "videos/chunk-000/observation.images.ego_view/episode_000001.mp4"
    src = path.resolve()
    path.unlink()
    write_episode_video(EpisodeVideo(src, 0.0, 300 / 20.0), 20.0, path)  # 300 of 470 frames
    return ("videos", 1, "observation.images.ego_view")


def plant_missing_video(root):
    (root / "videos/chunk-000/observation.images.ego_view/episode_000003.mp4").unlink()
    return ("videos", 3, "observation.images.ego_view")


def plant_relative(root):
    _edit_episode(root, 2, lambda df: _set_action(df, lambda a, s: a - s))
    return ("convention", 2, "action")


def plant_lagging_actions(root):
    _edit_episode(root, 0, lambda df: _set_action(df, lambda a, s: np.roll(s, 1, axis=0)))
    return ("action_offset", 0, "action")


PLANTS = [
    plant_nan,
    plant_length,
    plant_task,
    plant_width,
    plant_modality,
    plant_timestamps,
    plant_video_frames,
    plant_missing_video,
    plant_relative,
    plant_lagging_actions,
]


def test_real_groot_sample_passes_with_warnings(gr1_groot):
    report = check_dataset(gr1_groot, progress=False)
    assert report["errors"] == 0
    kinds = {(f["check"], f["key"]) for f in report["findings"]}
    # GR00T's sample starts timestamps one frame late and lists a camera it has no files for
    assert kinds == {("timestamps", "timestamp"), ("videos", "observation.images.egoview")}
    assert report["action_lead_steps"]["median"] >= 1


@pytest.mark.parametrize("plant", PLANTS, ids=lambda p: p.__name__.removeprefix("plant_"))
def test_each_check_fails_on_its_planted_defect(gr1_groot, tmp_path, plant):
    root = _copy_v2(gr1_groot, tmp_path / "gr1")
    expected = plant(root)
    errors = _errors(root)
    assert expected in errors, errors
    assert len({e[0] for e in errors}) == 1, f"one defect, one kind of error: {errors}"


def test_v3_defects_and_cli_exit_code(sim_reach_small, tmp_path):
    assert _errors(sim_reach_small) == []
    root = tmp_path / "sim"
    shutil.copytree(sim_reach_small, root)
    data = root / "data/chunk-000/file-000.parquet"
    df = pd.read_parquet(data)
    ts = df["timestamp"].to_numpy().copy()
    ts[df["episode_index"].to_numpy() == 1] += 0.1  # episode 1 starts a frame late: video lookup shifts
    df["timestamp"] = ts
    df.to_parquet(data)
    assert ("timestamps", 1, "timestamp") in _errors(root, decode_videos=False)
    proc = run_cli("neon", ["data", "check", str(sim_reach_small), "--json", str(tmp_path / "r.json")])
    assert "passed, 0 errors" in proc.stdout
    assert json.loads((tmp_path / "r.json").read_text())["layout"] == "v3"
    with pytest.raises(AssertionError, match=r"failed \(1\)"):
        run_cli("neon", ["data", "check", str(root)])


def test_a_reset_inside_an_episode_is_a_state_jump_and_skips_are_reported(sim_reach_small, tmp_path):
    """The defect lerobot-record once had (the sim restarted its scene mid-episode): a joint jumps
    faster than the safety layer's speed allows, named by episode, frame and joint."""
    root = tmp_path / "sim"
    shutil.copytree(sim_reach_small, root)
    data = root / "data/chunk-000/file-000.parquet"
    df = pd.read_parquet(data)
    names = json.loads((root / "meta/info.json").read_text())["features"]["observation.state"]["names"]
    elbow = names.index("kLeftElbow.q")
    rows = np.flatnonzero(df["episode_index"].to_numpy() == 1)
    state = np.stack(df["observation.state"].to_numpy())
    state[rows[6] :, elbow] -= 1.25  # the jump of the bug report: 1.091 -> -0.159 between two frames
    df["observation.state"] = list(state.astype(np.float32))
    df.to_parquet(data)
    report = check_dataset(root, decode_videos=False, progress=False)
    jumps = [f for f in report["findings"] if f["check"] == "state_jump"]
    assert [(f["episode"], f["key"]) for f in jumps] == [(1, "kLeftElbow.q")]
    assert "frames 5 and 6" in jumps[0]["message"]
    long = check_dataset(sim_reach_small, decode_videos=False, progress=False, action_horizon=10_000)
    assert {f["check"] for f in long["findings"]} == {"horizon"}  # every episode is shorter than that


def test_skipped_checks_say_why(gr1_groot):
    report = check_dataset(gr1_groot, decode_videos=False, progress=False)
    assert report["checks_skipped"] == {
        "state_jump: observation.state names no G1 joint (e.g. 'kLeftElbow.q')": 5
    }

"""Synthetic data engine: spec validation, randomised generation with provenance (parallel,
resumable), the physics filter (one planted trajectory per rejection reason) and the IDM."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from helpers import run_cli, run_process
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_policy_neon.data.provenance import read_provenance
from lerobot_policy_neon.g1.embodiment import action_names
from lerobot_policy_neon.sim.env import NeonG1Env
from lerobot_policy_neon.synth.generate import _generate_part, generate
from lerobot_policy_neon.synth.spec import load_spec, spec_from_dict
from lerobot_policy_neon.synth.validate import validate

VARIATIONS = {
    "object_color_jitter": 0.1,
    "workspace_shift": [0.02, 0.03],
    "distractors": [0, 2],
    "table_colors": [[0.3, 0.3, 0.35], [0.62, 0.62, 0.58]],
    "light_intensity": [0.7, 1.3],
    "camera_tilt_deg": 2.0,
    "camera_fovy": [66, 74],
}


def _spec(tmp_path: Path, name="t", tasks=None, **kw) -> Path:
    spec = {
        "name": name,
        "seed": 7,
        "image_size": 64,
        "tasks": tasks or [{"task": "reach", "episodes": 3}],
        "variations": VARIATIONS,
        "episodes_per_part": 2,
        **kw,
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.parametrize(
    "patch, field",
    [
        ({"colour": 1}, "unknown keys ['colour']"),
        ({"tasks": [{"task": "juggle", "episodes": 2}]}, "tasks[0].task"),
        ({"tasks": [{"task": "reach", "episodes": 0}]}, "tasks[0].episodes"),
        (
            {"tasks": [{"task": "push", "episodes": 2, "templates": ["push the {color} block"]}]},
            "tasks[0].templates[0]",
        ),
        ({"variations": {"object_scale": [1.2, 0.9]}}, "variations.object_scale"),
        ({"variations": {"fog": 0.3}}, "variations: unknown keys ['fog']"),
        ({"variations": {"distractors": [0, 5]}}, "variations.distractors"),
        ({"control_mode": "legs_only"}, "control_mode"),
        ({"control_mode": "whole_body", "tasks": [{"task": "walk_to", "episodes": 1}]}, "tasks[walk_to]"),
        ({"cameras": ["wrist"]}, "cameras"),
    ],
)
def test_spec_errors_name_the_field(patch, field):
    base = {"name": "x", "tasks": [{"task": "reach", "episodes": 2}]}
    with pytest.raises(ValueError) as e:
        spec_from_dict({**base, **patch})
    assert field in str(e.value)


def test_shipped_specs_parse():
    specs = sorted((Path(__file__).resolve().parents[1] / "configs" / "synth").glob("*.yaml"))
    assert specs
    for path in specs:
        assert load_spec(path).tasks


def test_spec_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_spec(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_spec(bad)


def test_variations_change_the_scene_and_replay_exactly():
    env = NeonG1Env(task="push", image_size=64, variations=VARIATIONS)
    plain = NeonG1Env(task="push", image_size=64)
    obs_a, _ = env.reset(seed=3)
    values = env.variation
    obs_b, _ = env.reset(seed=3, options={"variation": values})  # replay from provenance values
    np.testing.assert_array_equal(obs_a["pixels"]["ego_view"], obs_b["pixels"]["ego_view"])
    obs_c, _ = env.reset(seed=4)
    assert env.variation != values
    assert not np.array_equal(obs_a["pixels"]["ego_view"], obs_c["pixels"]["ego_view"])
    # the shared compiled model is never modified: a plain env still renders the default table
    p1, _ = plain.reset(seed=3)
    p2, _ = NeonG1Env(task="push", image_size=64).reset(seed=3)
    np.testing.assert_array_equal(p1["pixels"]["ego_view"], p2["pixels"]["ego_view"])
    for e in (env, plain):
        e.close()


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("synth")
    spec = _spec(tmp, tasks=[{"task": "reach", "episodes": 3}, {"task": "lift_box", "episodes": 1}])
    out = tmp / "gen"
    run_cli("neon", ["synth", "generate", str(spec), "--out", str(out), "--workers", "2"])
    return spec, out


def test_generate_writes_dataset_with_provenance(generated):
    spec_path, out = generated
    spec = load_spec(spec_path)
    ds = LeRobotDataset("neon/synth_t", root=out, video_backend="pyav")
    prov = read_provenance(out)
    assert ds.num_episodes == len(prov) == 4
    assert [p["task"] for p in prov] == ["reach", "reach", "reach", "lift_box"]
    for i, p in enumerate(prov):
        assert p["episode_index"] == i and p["spec_hash"] == spec.hash and p["success"] is True
        assert p["generator"].startswith("lerobot_policy_neon ")
        assert set(p["variation"]) >= {"object_rgb_delta", "workspace_shift", "table_rgb", "camera_fovy"}
        assert p["template"] in NeonG1Env(task=p["task"]).task_obj.templates
        lo = int(ds.meta.episodes["dataset_from_index"][i])
        assert ds[lo]["task"] == p["instruction"]
        assert int(ds.meta.episodes["length"][i]) == p["steps"]
    assert len({json.dumps(p["variation"]) for p in prov}) == 4  # every episode its own scene
    assert not any(out.parent.glob(".gen.*")), "parts and partial folders are cleaned up"


def test_generate_resumes_after_interruption(generated, tmp_path):
    spec_path, done = generated
    spec = load_spec(spec_path)
    out = tmp_path / "gen"
    parts = tmp_path / ".gen.parts"
    parts.mkdir()
    (parts / "spec_hash").write_text(spec.hash)
    # an interrupted run: part 0 finished, part 1 torn mid-write
    _generate_part((spec.to_dict(), "reach", 0, 2, str(parts / "reach-000000")))
    (parts / "reach-000002.partial").mkdir()
    (parts / "reach-000002.partial" / "junk").write_text("torn")
    r = generate(spec_path, out, progress=False)
    assert r["parts_resumed"] == 1 and r["episodes"] == 4
    strip = [{k: v for k, v in p.items() if k != "generator"} for p in read_provenance(out)]
    assert strip == [{k: v for k, v in p.items() if k != "generator"} for p in read_provenance(done)]
    with pytest.raises(FileExistsError):
        generate(spec_path, out, progress=False)
    other = _spec(tmp_path, name="t", seed=8)
    (tmp_path / ".gen2.parts").mkdir()
    (tmp_path / ".gen2.parts" / "spec_hash").write_text(spec.hash)
    with pytest.raises(ValueError, match="another spec"):
        generate(other, tmp_path / "gen2", progress=False)


# ---------------------------------------------------------------- physics filter


def _edit_actions(root: Path, ep: int, fn) -> None:
    path = root / "data/chunk-000/file-000.parquet"
    df = pd.read_parquet(path)
    rows = df.index[df["episode_index"] == ep]
    acts = np.stack(df.loc[rows, "action"].to_numpy()).astype(np.float32)
    new = fn(acts)
    df["action"] = df["action"].astype(object)
    for r, a in zip(rows, new, strict=True):
        df.at[r, "action"] = a.astype(np.float32)
    df.to_parquet(path)


def _edit_provenance(root: Path, fn) -> None:
    prov = read_provenance(root)
    prov = [q for q in (fn(p) for p in prov) if q is not None]
    (root / "meta/provenance.jsonl").write_text("".join(json.dumps(p) + "\n" for p in prov))


def test_filter_accepts_expert_and_rejects_each_planted_defect(generated, tmp_path):
    _, src = generated
    clean = validate(src, tmp_path / "clean", progress=False)
    assert clean["yield"] == 1.0, clean["episodes_detail"]

    root = tmp_path / "planted"
    shutil.copytree(src, root)
    names = list(action_names("arms_only"))
    elbow = names.index("kLeftElbow.q")

    def nan(a):
        a[2, 0] = np.nan
        return a

    def beyond_limit(a):
        a[:, elbow] = 3.0  # the elbow's range ends at 2.09
        return a

    def jump(a):
        a[len(a) // 2 :, elbow] += 0.5  # 5 rad/s between two targets at 10 fps, inside the range
        return a

    def hold(a):
        return np.repeat(a[:1], len(a), axis=0)  # never moves: the marker is not reached

    _edit_actions(root, 0, nan)
    _edit_actions(root, 1, jump)
    # episode 3 (lift_box): replayed in a scene whose box is 1.5x: the palms squeeze into it
    _edit_provenance(
        root,
        lambda p: (
            {**p, "variation": {**p["variation"], "object_scale": 1.5}} if p["episode_index"] == 3 else p
        ),
    )
    report = validate(root, tmp_path / "out1", progress=False)
    got = {v["episode_index"]: v["reason"] for v in report["episodes_detail"]}
    assert got == {0: "non_finite", 1: "velocity_limit", 2: None, 3: "penetration"}, report

    root2 = tmp_path / "planted2"
    shutil.copytree(src, root2)
    _edit_actions(root2, 0, beyond_limit)
    _edit_provenance(root2, lambda p: None if p["episode_index"] == 1 else p)
    _edit_actions(root2, 2, hold)
    report = validate(root2, tmp_path / "out2", progress=False)
    assert report["reasons"] == {"joint_limit": 1, "no_provenance": 1, "task_failed": 1}
    detail = next(v for v in report["episodes_detail"] if v["reason"] == "joint_limit")["detail"]
    assert "kLeftElbow.q" in detail
    kept = LeRobotDataset("x", root=tmp_path / "out2", video_backend="pyav")
    assert kept.num_episodes == 1
    prov = read_provenance(tmp_path / "out2")
    assert [p["source_episode"] for p in prov] == [3] and [p["episode_index"] for p in prov] == [0]
    assert json.loads((tmp_path / "out2/meta/validation_report.json").read_text())["accepted"] == 1


def test_filter_rejects_a_fall(tmp_path):
    spec = _spec(tmp_path, name="wb", tasks=[{"task": "reach", "episodes": 1}], control_mode="whole_body")
    src = tmp_path / "wb"
    generate(spec, src, progress=False)
    names = list(action_names("whole_body"))
    knees = [names.index("kLeftKnee.q"), names.index("kRightKnee.q")]

    def crouch(a):
        for t in range(1, len(a)):
            a[t, knees] = np.minimum(a[t - 1, knees] + 0.3, 2.8)
        return a

    assert validate(src, tmp_path / "ok", progress=False)["yield"] == 1.0
    _edit_actions(src, 0, lambda a: crouch(np.concatenate([a, np.repeat(a[-1:], 20, 0)])[: len(a)]))
    with pytest.raises(RuntimeError, match="fall"):
        validate(src, tmp_path / "out", progress=False)


def test_filter_cli(generated, tmp_path):
    _, src = generated
    proc = run_cli("neon", ["synth", "validate", str(src), "--out", str(tmp_path / "v")])
    assert "accepted 4/4 (100%)" in proc.stdout
    # a limit nothing meets: the report still comes, exit 1, no dataset
    args = ["synth", "validate", str(src), "--out", str(tmp_path / "none"), "--max-joint-speed", "1e-4"]
    proc = run_process([str(Path(sys.executable).with_name("neon")), *args])
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "accepted 0/4 (0%); rejected by reason: {'velocity_limit': 4}" in proc.stdout
    assert not (tmp_path / "none").exists()


# ---------------------------------------------------------------- inverse dynamics model


@pytest.mark.slow
def test_idm_labels_beat_the_constant_baseline_and_label_videos(generated, tmp_path):
    from conftest import have_pretrained_cpu_weights

    from lerobot_policy_neon.data.layout import DatasetLayout
    from lerobot_policy_neon.groot.video import write_episode_video

    _, seed_ds = generated
    held = tmp_path / "held"
    generate(
        _spec(tmp_path, name="held", seed=99, tasks=[{"task": "reach", "episodes": 3}]), held, progress=False
    )
    idm = tmp_path / "idm"
    args = ["synth", "idm", "train", "--dataset", str(seed_ds), "--out", str(idm), "--steps", "400"]
    run_cli("neon", args + ([] if have_pretrained_cpu_weights() else ["--random-trunk"]))
    proc = run_cli(
        "neon",
        ["synth", "idm", "label", "--idm", str(idm), "--input", str(held), "--out", str(tmp_path / "lab")],
    )
    mae = json.loads(proc.stdout[proc.stdout.index("{") :])["action_mae_vs_withheld_truth"]

    layout = DatasetLayout(held)
    truth = np.concatenate(
        [np.stack(layout.episode_rows(e)["action"].to_numpy()) for e in layout.episode_indices()]
    )
    seed_layout = DatasetLayout(seed_ds)
    seed_actions = np.concatenate(
        [np.stack(seed_layout.episode_rows(e)["action"].to_numpy()) for e in seed_layout.episode_indices()]
    )
    constant = np.abs(truth - seed_actions.mean(0)).mean()  # the best label without looking at the episode
    assert mae < 0.6 * constant, (mae, constant)

    labelled = LeRobotDataset("lab", root=tmp_path / "lab", video_backend="pyav")
    assert labelled.num_episodes == 3 and labelled.num_frames == len(truth)

    # video only: the recorded states are never read, so scrambling them changes no label
    scrambled = tmp_path / "scrambled"
    shutil.copytree(held, scrambled)
    for part in (scrambled / "data").rglob("*.parquet"):
        rows = pd.read_parquet(part)
        rng = np.random.default_rng(0)
        rows["observation.state"] = [
            rng.normal(size=len(s)).astype(np.float32) for s in rows["observation.state"]
        ]
        rows.to_parquet(part)
    video = {}
    for name, src in (("clean", held), ("scrambled", scrambled)):
        out = tmp_path / f"video_{name}"
        proc = run_cli(
            "neon",
            [
                "synth",
                "idm",
                "label",
                "--idm",
                str(idm),
                "--input",
                str(src),
                "--out",
                str(out),
                "--no-state",
            ],
        )
        video[name] = json.loads(proc.stdout[proc.stdout.index("{") :])
        lab = DatasetLayout(out)
        video[name]["labels"] = np.concatenate(
            [np.stack(lab.episode_rows(e)["action"].to_numpy()) for e in lab.episode_indices()]
        )
    np.testing.assert_array_equal(video["clean"]["labels"], video["scrambled"]["labels"])
    groups = video["clean"]["action_mae_by_group"]
    assert set(groups) == {"arms", "locomotion"}, groups  # arms_only: 14 arm joints + 3 commands
    assert set(video["clean"]["state_mae_by_group"]) == {"arms", "locomotion"}  # the IDM estimated the states
    prov = read_provenance(tmp_path / "lab")
    assert prov[0]["actions"] == "idm:idm" and prov[0]["seed"] == read_provenance(held)[0]["seed"]

    clips = tmp_path / "clips"
    n = write_episode_video(
        layout.video(0, "observation.images.ego_view"), layout.fps, clips / "clip_000.mp4"
    )
    (clips / "clip_000.txt").write_text("reach the red dot with the left hand\n")
    run_cli(
        "neon",
        ["synth", "idm", "label", "--idm", str(idm), "--input", str(clips), "--out", str(tmp_path / "vid")],
    )
    vid = LeRobotDataset("vid", root=tmp_path / "vid", video_backend="pyav")
    assert vid.num_frames == n and vid[0]["task"] == "reach the red dot with the left hand"
    assert np.isfinite(
        np.stack(DatasetLayout(tmp_path / "vid").episode_rows(0)["observation.state"].to_numpy())
    ).all()


def test_generate_with_a_policy_instead_of_the_expert(tmp_path):
    from serving_helpers import save_tiny_checkpoint

    ckpt = save_tiny_checkpoint(tmp_path / "ckpt")
    spec = _spec(
        tmp_path, name="pol", tasks=[{"task": "reach", "episodes": 1}], policy=str(ckpt), keep_failures=True
    )
    out = tmp_path / "pol"
    r = generate(spec, out, progress=False)
    prov = read_provenance(out)
    assert r["episodes"] == 1 and prov[0]["generator"].endswith(f"/policy:{ckpt}")
    assert (
        prov[0]["steps"] == NeonG1Env(task="reach").task_obj.max_steps
    )  # an untrained policy never succeeds
    with pytest.raises(ValueError, match="not a checkpoint folder"):
        spec_from_dict({"name": "x", "tasks": [{"task": "reach", "episodes": 1}], "policy": str(tmp_path)})


def test_a_checkpoint_that_needs_eef_state_and_lidar_drives_synth_generate(tmp_path):
    from serving_helpers import save_tiny_checkpoint

    ckpt = save_tiny_checkpoint(tmp_path / "ckpt", eef_and_lidar=True)  # requires both modalities
    spec = _spec(
        tmp_path, name="mod", tasks=[{"task": "reach", "episodes": 1}], policy=str(ckpt), keep_failures=True
    )
    run_cli("neon", ["synth", "generate", str(spec), "--out", str(tmp_path / "mod")])
    ds = LeRobotDataset("mod", root=tmp_path / "mod", video_backend="pyav")
    assert ds[0]["observation.eef_state"].shape == (14,) and ds[0]["observation.lidar"].shape == (128, 4)

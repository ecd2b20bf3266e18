"""`neon sim record`: one multi-task dataset per suite, with the provenance that lets training swap
phrasings of the same meaning (and never the held-out ones)."""

import json

import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

from lerobot_policy_neon.cli import main as neon
from lerobot_policy_neon.data.phrasings import phrasing_groups
from lerobot_policy_neon.data.provenance import read_provenance
from lerobot_policy_neon.sim.tasks import TASKS, make_task


@pytest.fixture(scope="module")
def suite_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("suite") / "goal_object"
    assert (
        neon(
            [
                "sim",
                "record",
                "--suite",
                "touch_object,table_goal",
                "--episodes",
                "3",
                "--out",
                str(out),
                "--image-size",
                "32",
            ]
        )
        == 0
    )
    return out


def test_record_writes_every_task_of_the_suite_with_provenance(suite_data):
    meta = LeRobotDatasetMetadata("neon/touch_object_table_goal", root=suite_data)
    assert meta.total_episodes == 6
    prov = read_provenance(suite_data)
    assert [p["task"] for p in prov].count("touch_object") == 3 and [p["task"] for p in prov].count(
        "table_goal"
    ) == 3
    for p in prov:
        assert p["success"] and p["instruction"] in make_task(p["task"]).instructions(p["slots"])
    assert set(meta.tasks.index) == {p["instruction"] for p in prov}


def test_phrasing_groups_hold_the_same_meaning_and_no_heldout_phrasing(suite_data):
    groups = phrasing_groups(suite_data)
    prov = {p["instruction"]: p for p in read_provenance(suite_data)}
    assert set(groups) == set(prov)
    for said, others in groups.items():
        p = prov[said]
        task = make_task(p["task"])
        assert others and said not in others
        assert set(others) <= set(task.instructions(p["slots"]))
        assert not set(others) & set(task.instructions(p["slots"], "heldout"))


def test_feature_cache_holds_every_phrasing_training_may_swap_in(suite_data, tmp_path):
    from helpers import tiny_config

    from lerobot_policy_neon.data.feature_cache import FeatureCache, build_feature_cache

    cfg = tiny_config(image_size=32)
    cfg.input_features, cfg.output_features = {}, {}
    out = build_feature_cache(
        cfg, "neon/touch_object_table_goal", suite_data, tmp_path / "cache", progress=False
    )
    held = FeatureCache(out).texts()
    for said, others in phrasing_groups(suite_data).items():
        assert said in held and set(others) <= set(held)
    assert json.loads((out / "cache.json").read_text())["identity"]["backbone"]["text_tokens"] is True


def test_unknown_suite_is_an_error_naming_the_suites(tmp_path):
    with pytest.raises(ValueError, match="g1_object"):
        neon(["sim", "record", "--suite", "g1_objekt", "--episodes", "1", "--out", str(tmp_path / "x")])
    assert "touch_object" in TASKS


def test_recorded_frames_are_the_renders_eval_sees(suite_data):
    """A policy trains on decoded video and is evaluated on raw renders: the two must agree.
    LeRobot's default AV1 4:2:0 crf-30 moved a 128 px pixel by 0.012 on average and flipped which
    block a trained policy picked; the sim records lossless H.264 4:4:4 (`sim_video_encoder`)."""
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_policy_neon.sim.env import NeonG1Env

    ds = LeRobotDataset("neon/touch_object_table_goal", root=suite_data, video_backend="pyav")
    prov = read_provenance(suite_data)
    env = NeonG1Env(task="touch_object", image_size=32)
    for ep in range(3):
        p = prov[ep]
        assert p["task"] == "touch_object"
        options = {"slots": p["slots"], "variation": p["variation"]}
        obs, _ = env.reset(seed=p["seed"], options=options)
        raw = obs["pixels"]["ego_view"].astype(np.float32) / 255
        first = int(ds.meta.episodes["dataset_from_index"][ep])
        decoded = ds[first]["observation.images.ego_view"].permute(1, 2, 0).numpy()
        assert np.abs(decoded - raw).max() <= 3 / 255, f"episode {ep}: decoded frame is not the render"
    env.close()


def test_settle_steps_record_the_expert_holding_still_after_success(tmp_path):
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    def record(settle: int):
        out = tmp_path / f"settle{settle}"
        args = ["sim", "record", "--suite", "touch_object", "--episodes", "2", "--out", str(out)]
        assert neon([*args, "--image-size", "32", "--settle-steps", str(settle)]) == 0
        return LeRobotDataset("neon/touch_object", root=out, video_backend="pyav")

    plain, settled = record(0), record(6)
    lengths = [[int(n) for n in ds.meta.episodes["length"]] for ds in (plain, settled)]
    assert [b - a for a, b in zip(*lengths, strict=True)] == [6, 6]  # the same scenes, 6 steps longer
    actions = np.stack([np.asarray(a) for a in settled.hf_dataset["action"]])
    end = lengths[1][0]  # the first episode's settled steps repeat the targets of its last real step
    assert np.allclose(actions[end - 7 : end], actions[end - 7])
    assert np.allclose(
        actions[: end - 6], np.stack([np.asarray(a) for a in plain.hf_dataset["action"]])[: end - 6]
    )

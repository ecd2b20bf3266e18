"""`neon eval instruction-follow` groups an --every-instruction recording by scene and scores each
first-chunk decision against the scene's expert chunks."""

import numpy as np
import pytest

from lerobot_policy_neon.cli import main as neon
from lerobot_policy_neon.data.provenance import read_provenance
from lerobot_policy_neon.evaluation.instruction_follow import follow_rate, scene_groups


@pytest.fixture(scope="module")
def every_instruction(tmp_path_factory):
    out = tmp_path_factory.mktemp("follow") / "touch"
    args = ["sim", "record", "--suite", "touch_object", "--episodes", "2", "--out", str(out)]
    assert neon([*args, "--image-size", "32", "--every-instruction"]) == 0
    return out


def test_scenes_are_the_episodes_of_one_seed_each_naming_another_object(every_instruction):
    prov = read_provenance(every_instruction)
    groups = scene_groups(prov)
    assert [len(g) for g in groups] == [4, 4] and sorted(sum(groups, [])) == list(range(8))
    for g in groups:
        assert len({prov[ep]["slots"]["object"] for ep in g}) == 4


def test_follow_rate_is_one_for_the_named_chunk_and_chance_for_a_fixed_choice():
    rng = np.random.default_rng(0)
    chunks = {ep: rng.normal(size=(8, 17)) for ep in range(8)}
    groups = [[0, 1, 2, 3], [4, 5, 6, 7]]
    named = follow_rate(groups, chunks.__getitem__, lambda ep: chunks[ep] + 0.01)
    assert named["follow_rate"] == 1.0 and named["chance"] == 0.25 and named["decisions"] == 8
    assert named["mse_named"] == pytest.approx(1e-4) and named["mse_others"] > 1.0
    first = follow_rate(groups, chunks.__getitem__, lambda ep: chunks[4 * (ep // 4)])
    assert first["follow_rate"] == 0.25  # the words ignored: one decision in four is right
    assert first["mse_named"] == pytest.approx(
        np.mean([np.mean((chunks[4 * (ep // 4)] - chunks[ep]) ** 2) for ep in range(8)])
    )
    with pytest.raises(ValueError, match="every-instruction"):
        follow_rate([], chunks.__getitem__, chunks.__getitem__)


@pytest.mark.slow
def test_cli_scores_a_trained_checkpoint_on_every_scene(every_instruction, tmp_path):
    import json

    from helpers import run_cli, tiny_train_args

    repo = "neon/touch_object"
    run_cli("lerobot-train", tiny_train_args(every_instruction, repo, tmp_path / "train", image=32))
    ckpt = tmp_path / "train" / "checkpoints" / "last" / "pretrained_model"
    out = run_cli(
        "neon",
        [
            "eval",
            "instruction-follow",
            f"--policy.path={ckpt}",
            f"--dataset.repo_id={repo}",
            f"--dataset.root={every_instruction}",
        ],
    )
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert (report["scenes"], report["decisions"], report["chance"]) == (2, 8, 0.25)
    assert report["mse_others"] > 0  # the scene's expert chunks were read and differ

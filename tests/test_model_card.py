import json

from helpers import run_cli, tiny_config
from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

from lerobot_policy_neon.modeling_neon import NeonPolicy


def test_hub_card_hook_has_what_a_neon_user_needs(toy_dataset):
    policy = NeonPolicy(tiny_config())
    meta = LeRobotDatasetMetadata("neon/toy_g1", root=toy_dataset)

    class TrainCfg:
        steps, batch_size = 1234, 16

    card = str(
        policy.generate_model_card("neon/toy_g1", "neon", None, ["g1"], cfg=TrainCfg(), dataset_meta=meta)
    )
    for needle in (
        "tiny:torchvision",
        "frozen: True",
        "select_layer",
        "arms_only",
        "`kLeftElbow.q` | arms | rad",
        "`loco.vx` | locomotion | m/s",
        "Chunk size 16",
        f"{policy.trainable_parameters():,} trainable",
        "neon/toy_g1",
        f"{meta.total_episodes} episodes, {meta.total_frames} frames",
        "1234 steps",
        "beta",
        "lerobot-eval --policy.path",
        "library_name: lerobot",
        "conditioning `xattn`",
    ):
        assert needle in card, needle


def test_neon_card_cli_reports_eval_results(tmp_path):
    policy = NeonPolicy(tiny_config())
    ckpt = tmp_path / "pretrained_model"
    policy.save_pretrained(ckpt)
    from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors

    for p in make_neon_pre_post_processors(policy.config):
        p.save_pretrained(ckpt)
    (tmp_path / "eval_info.json").write_text(json.dumps({"overall": {"pc_success": 62.0, "n_episodes": 50}}))
    run_cli("neon", ["card", str(ckpt)])
    text = (ckpt / "README.md").read_text()
    assert "62.0% success over 50 episodes" in text and "Training data unknown" in text

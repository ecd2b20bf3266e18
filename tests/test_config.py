import pytest
from helpers import tiny_config

from lerobot_policy_neon.configuration_neon import NeonConfig


@pytest.mark.parametrize(
    "field,value,expect",
    [
        ("control_mode", "legs_only", "arms_only"),
        ("head_type", "mlp", "golf"),
        ("conditioning", "concat", "xattn"),
        ("backbone_dtype", "int3", "bfloat16"),
        ("backbone_family", "llama", "qwen2_5_vl"),
        ("n_obs_frames", 0, "positive"),
        ("drop_n_last_frames", -1, ">= 0"),
    ],
)
def test_validation_names_field_and_allowed_values(field, value, expect):
    with pytest.raises(ValueError) as err:
        NeonConfig(device="cpu", **{field: value})
    assert f"NeonConfig.{field}" in str(err.value) and expect in str(err.value)


def test_n_action_steps_bounded_by_chunk():
    with pytest.raises(ValueError, match="n_action_steps"):
        NeonConfig(device="cpu", chunk_size=8, n_action_steps=16)


def test_window_is_expressed_through_observation_delta_indices():
    cfg = NeonConfig(device="cpu", n_obs_frames=4, frame_stride=2)
    assert cfg.observation_delta_indices == [-6, -4, -2, 0]
    assert cfg.action_delta_indices == list(range(16))


@pytest.mark.parametrize("mode,dims", [("arms_only", 17), ("upper_body", 20), ("whole_body", 29)])
def test_control_mode_dims(mode, dims):
    cfg = NeonConfig(device="cpu", control_mode=mode)
    assert cfg.action_dim == dims and len(cfg.action_feature_names) == dims


def test_recipe_presets():
    cfg = NeonConfig(device="cpu")
    opt, sched = cfg.get_optimizer_preset(), cfg.get_scheduler_preset()
    assert opt.betas[0] == 0.85 and opt.grad_clip_norm == 0.3
    assert sched.num_warmup_steps > 0 and sched.peak_lr == cfg.optimizer_lr


def test_action_width_must_match_control_mode():
    from lerobot.configs.types import FeatureType, PolicyFeature

    cfg = tiny_config()
    cfg.output_features = {"action": PolicyFeature(FeatureType.ACTION, (29,))}
    with pytest.raises(ValueError, match="17 action dims"):
        cfg.validate_features()

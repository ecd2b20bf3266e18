import pytest
import torch
from conftest import NO_CPU_WEIGHTS, have_pretrained_cpu_weights
from helpers import CAM, live_batch, tiny_config
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.processor import PolicyProcessorPipeline
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from safetensors import safe_open

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors


def stats(dim=17):
    return {
        "observation.state": {"mean": torch.zeros(dim), "std": torch.ones(dim)},
        "action": {"mean": torch.full((dim,), 0.5), "std": torch.full((dim,), 2.0)},
    }


@pytest.fixture(scope="module")
def policy():
    torch.manual_seed(0)
    return NeonPolicy(tiny_config()).eval()


def test_missing_camera_names_the_key(policy):
    batch = live_batch()
    del batch[CAM]
    with pytest.raises(KeyError, match="observation.images.ego_view"):
        policy.predict_action_chunk(batch)


def test_missing_state_names_the_key(policy):
    batch = live_batch()
    del batch["observation.state"]
    with pytest.raises(KeyError, match="observation.state"):
        policy.predict_action_chunk(batch)


def test_wrong_state_width_says_expected(policy):
    with pytest.raises(ValueError, match=r"width 20, expected 17"):
        policy.predict_action_chunk(live_batch(state_dim=20))


def test_instruction_must_be_a_string(policy):
    batch = live_batch()
    batch["task"] = [3, 4]
    with pytest.raises(TypeError, match="'task'"):
        policy.predict_action_chunk(batch)
    pre, _ = make_neon_pre_post_processors(policy.config, stats())
    obs = live_batch(b=1)
    obs["task"] = 7
    with pytest.raises(TypeError, match="'task' must be a string"):
        pre(obs)


def test_unknown_backbone_family_is_refused():
    with pytest.raises(ValueError, match="tiny:gpt"):
        NeonPolicy(tiny_config(backbone="tiny:gpt"))


def test_action_names_from_dataset_must_match_control_mode():
    class Meta:
        features = {"action": {"names": [f"j{i}" for i in range(17)]}}

    with pytest.raises(ValueError, match="control_mode='arms_only'"):
        NeonPolicy(tiny_config(), dataset_meta=Meta())


def test_trainable_parameters_exclude_frozen_backbone(policy):
    trainable = {id(p) for p in policy.get_optim_params()}
    assert all(id(p) not in trainable for p in policy.model.backbone.parameters())
    assert trainable and policy.trainable_parameters() == sum(p.numel() for p in policy.get_optim_params())


def test_default_decoder_is_about_eight_million_parameters():
    """Golf decoder with the default 'query+film' language fusion (docs/architecture.md)."""
    from helpers import features

    inp, out = features()
    cfg = NeonConfig(backbone="tiny:torchvision", device="cpu", input_features=inp, output_features=out)
    n = NeonPolicy(cfg).trainable_parameters()
    assert 7.0e6 < n < 9.0e6, n


def test_select_action_pops_a_queued_chunk(policy):
    policy.config.n_action_steps = 4
    policy.reset()
    batch = live_batch(b=1)
    first = [policy.select_action(batch) for _ in range(4)]
    policy.reset()
    chunk = policy.predict_action_chunk(batch)
    torch.testing.assert_close(torch.stack(first, 1), chunk[:, :4])
    policy.config.n_action_steps = 16


def _save_and_reload(policy, tmp_path, dataset_stats):
    pre, post = make_neon_pre_post_processors(policy.config, dataset_stats)
    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)
    loaded = NeonPolicy.from_pretrained(tmp_path)
    pre2 = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_preprocessor.json")
    post2 = PolicyProcessorPipeline.from_pretrained(
        tmp_path,
        config_filename="policy_postprocessor.json",
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return (pre, post), loaded, (pre2, post2)


def test_save_load_gives_identical_actions(tmp_path, policy):
    (pre, post), loaded, (pre2, post2) = _save_and_reload(policy, tmp_path, stats())
    obs = live_batch(b=1)
    obs["task"] = "reach the red marker"
    policy.reset()
    before = post(policy.predict_action_chunk(pre(dict(obs))))
    after = post2(loaded.predict_action_chunk(pre2(dict(obs))))
    assert torch.equal(before, after)
    with safe_open(tmp_path / "model.safetensors", "pt") as f:  # a random twin has no source: it is saved
        assert any(k.startswith("model.backbone.") for k in f.keys())
    # its tokenizer was built in code: saved into the checkpoint and reloaded from there
    assert (tmp_path / "backbone_processor" / "tokenizer.json").is_file()
    assert loaded.model.backbone.text.tokenizer.name_or_path == str(tmp_path / "backbone_processor")


@pytest.mark.skipif(not have_pretrained_cpu_weights(), reason=NO_CPU_WEIGHTS)
def test_pretrained_backbone_is_referenced_not_saved(tmp_path):
    from helpers import features

    inp, out = features()
    cfg = NeonConfig(
        backbone="torchvision:mobilenet_v2_s16",
        device="cpu",
        image_size=64,
        input_features=inp,
        output_features=out,
    )
    policy = NeonPolicy(cfg).eval()
    _, loaded, _ = _save_and_reload(policy, tmp_path, stats())
    with safe_open(tmp_path / "model.safetensors", "pt") as f:
        keys = list(f.keys())
    assert keys and not any(k.startswith("model.backbone.") for k in keys)
    size_mb = (tmp_path / "model.safetensors").stat().st_size / 2**20
    assert size_mb < 4 * policy.trainable_parameters() / 2**20 + 1
    batch = live_batch(b=1)
    assert torch.equal(policy.predict_action_chunk(batch), loaded.predict_action_chunk(batch))


def test_a_checkpoint_saved_before_neon_network_still_loads(tmp_path, policy):
    """0.2 checkpoints have the networks' keys at the top level ("head.*"), not under "model."."""
    from safetensors.torch import load_file, save_file

    policy.save_pretrained(tmp_path)
    state = load_file(tmp_path / "model.safetensors")
    save_file({k.removeprefix("model."): v for k, v in state.items()}, tmp_path / "model.safetensors")
    loaded = NeonPolicy.from_pretrained(tmp_path).eval()
    batch = live_batch(b=1)
    policy.reset()
    loaded.reset()
    assert torch.equal(policy.predict_action_chunk(dict(batch)), loaded.predict_action_chunk(dict(batch)))


def test_corrupt_checkpoint_is_refused(tmp_path, policy):
    from safetensors.torch import save_file

    policy.save_pretrained(tmp_path)
    save_file({"model.head.out.bias": torch.zeros(17)}, tmp_path / "model.safetensors")
    with pytest.raises(RuntimeError, match="missing"):
        NeonPolicy.from_pretrained(tmp_path)


def _load_samples(root, repo_id, cfg):
    fps = LeRobotDataset(repo_id, root=root, video_backend="pyav").fps
    delta = {CAM: [i / fps for i in cfg.observation_delta_indices], "action": [i / fps for i in range(16)]}
    ds = LeRobotDataset(repo_id, root=root, delta_timestamps=delta, video_backend="pyav")
    return next(iter(torch.utils.data.DataLoader(ds, batch_size=len(ds)))), ds.meta.stats


def test_learns_image_and_state_dependent_actions(toy_dataset, toy_dataset_test):
    """On actions that depend on the image and the state, training beats the constant mean widely."""
    torch.manual_seed(0)
    cfg = tiny_config(n_obs_frames=2, hidden_dim=128, optimizer_lr=1e-3)
    train, ds_stats = _load_samples(toy_dataset, "neon/toy_g1", cfg)
    test, _ = _load_samples(toy_dataset_test, "neon/toy_g1_test", cfg)
    policy = NeonPolicy(cfg)
    pre, post = make_neon_pre_post_processors(cfg, ds_stats)
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-3, betas=(0.85, 0.99))
    n = train["action"].shape[0]
    policy.train()
    for _ in range(250):
        idx = torch.randint(0, n, (16,))
        batch = {k: (v[idx] if torch.is_tensor(v) else [v[i] for i in idx]) for k, v in train.items()}
        loss, _ = policy(pre(batch))
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.get_optim_params(), 0.3)
        opt.step()
    policy.eval()
    with torch.no_grad():
        pred = post(policy.predict_action_chunk(pre(dict(test))))
    target = test["action"]
    valid = ~test["action_is_pad"]
    mse_policy = (pred - target).square().mean(-1)[valid].mean()
    mse_mean = (torch.as_tensor(ds_stats["action"]["mean"]).float() - target).square().mean(-1)[valid].mean()
    assert mse_policy < 0.35 * mse_mean, (mse_policy.item(), mse_mean.item())


def test_drop_n_last_frames_keeps_each_episodes_first_frame():
    """lerobot-train's sampler fails when drop_n_last_frames leaves no frame of any episode."""

    class Meta:
        features = {}
        root = None

        def __init__(self, lengths):
            ends = torch.tensor(lengths).cumsum(0).tolist()
            self.episodes = {
                "dataset_from_index": [e - n for e, n in zip(ends, lengths, strict=True)],
                "dataset_to_index": ends,
            }

    short = tiny_config(drop_n_last_frames=8)
    NeonPolicy(short, dataset_meta=Meta([5, 12, 4]))
    assert short.drop_n_last_frames == 3
    long = tiny_config(drop_n_last_frames=8)
    NeonPolicy(long, dataset_meta=Meta([9, 12]))
    assert long.drop_n_last_frames == 8

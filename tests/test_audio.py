"""Audio: the frozen Whisper encoder option, its place in the policy, and Omni's native hearing."""

import numpy as np
import pytest
import torch
from helpers import features, live_batch

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.model.audio_encoder import WhisperAudioEncoder
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors

AUDIO = "observation.audio"
WINDOW = 8000  # 0.5 s at 16 kHz


def tone(b=2, hz=440.0, seed=0):
    t = torch.arange(WINDOW) / 16_000
    noise = torch.randn(b, WINDOW, generator=torch.Generator().manual_seed(seed)) * 0.01
    return torch.sin(2 * torch.pi * hz * t)[None] * 0.3 + noise


def audio_config(**kw):
    from lerobot.configs.types import FeatureType, PolicyFeature

    inp, out = features()
    inp[AUDIO] = PolicyFeature(FeatureType.STATE, (WINDOW,))
    kw = {"backbone": "tiny:torchvision", "image_size": 64, "hidden_dim": 64, "n_heads": 4, **kw}
    return NeonConfig(
        device="cpu",
        input_features=inp,
        output_features=out,
        use_audio=True,
        audio_encoder="tiny:whisper",
        **kw,
    )


@pytest.mark.parametrize("output,n", [("pooled", 1), ("tokens", 8)])
def test_whisper_encoder_pools_the_real_part_of_the_window(output, n):
    enc = WhisperAudioEncoder("tiny:whisper", output)
    a, b = enc(tone(hz=440.0)), enc(tone(hz=1500.0))
    assert a.shape == (2, n, enc.hidden_size) and not any(p.requires_grad for p in enc.parameters())
    assert (a - b).abs().max() > 1e-4, "a different sound must give different features"
    with pytest.raises(ValueError, match="observation.audio has 48000 samples"):
        enc(torch.zeros(1, 48_000))  # 3 s into a 2 s encoder


def test_policy_appends_audio_tokens_and_runs_without_audio():
    torch.manual_seed(0)
    policy = NeonPolicy(audio_config(audio_output="tokens", audio_tokens=4)).eval()
    batch = {**live_batch(), AUDIO: tone()}
    heard = policy.predict_action_chunk(dict(batch))
    policy.reset()
    other = policy.predict_action_chunk({**batch, AUDIO: tone(hz=1500.0)})
    policy.reset()
    deaf = policy.predict_action_chunk({k: v for k, v in batch.items() if k != AUDIO})  # absent: no error
    assert heard.shape == deaf.shape == (2, 16, 17)
    assert not torch.equal(heard, deaf) and not torch.equal(heard, other)


def test_audio_path_trains_and_round_trips(tmp_path):
    torch.manual_seed(0)
    policy = NeonPolicy(audio_config())
    batch = {**live_batch(b=4), AUDIO: tone(b=4)}
    batch["observation.images.ego_view"] = batch["observation.images.ego_view"][:, None].expand(
        -1, 4, -1, -1, -1
    )
    batch["action"] = torch.randn(4, 16, 17)
    loss, _ = policy(batch)
    loss.backward()
    assert policy.model.audio_proj[0].weight.grad.abs().sum() > 0
    policy.eval().save_pretrained(tmp_path)
    again = NeonPolicy.from_pretrained(tmp_path).eval()
    live = {**live_batch(), AUDIO: tone()}
    policy.reset()
    assert torch.equal(policy.predict_action_chunk(dict(live)), again.predict_action_chunk(dict(live)))


def test_waveform_is_not_normalised_by_the_preprocessor():
    cfg = audio_config()
    stats = {
        "observation.state": {"mean": np.zeros(17, np.float32), "std": np.ones(17, np.float32) * 2},
        "action": {"mean": np.zeros(17, np.float32), "std": np.ones(17, np.float32)},
        AUDIO: {"mean": np.ones(WINDOW, np.float32), "std": np.ones(WINDOW, np.float32) * 5},
    }
    pre, _ = make_neon_pre_post_processors(cfg, stats)
    wave = tone(b=1)[0]
    out = pre(
        {
            "observation.images.ego_view": torch.rand(3, 64, 64),
            "observation.state": torch.ones(17),
            AUDIO: wave,
            "task": "go",
        }
    )
    torch.testing.assert_close(out[AUDIO].reshape(-1), wave)
    torch.testing.assert_close(out["observation.state"][0], torch.full((17,), 0.5))
    assert AUDIO in cfg.input_features  # the policy still expects it


def test_omni_hears_natively_without_whisper():
    policy = NeonPolicy(audio_config(backbone="tiny:qwen2_5_omni", image_size=56))
    assert policy.model.native_audio and "audio_encoder" not in policy.model._modules
    batch = {**live_batch(image=56), AUDIO: tone()}
    assert policy.predict_action_chunk(batch).shape == (2, 16, 17)

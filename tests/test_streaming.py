"""Streaming encoding: a live frame goes through the backbone once; the window's other frames reuse
their features. Chunks equal the full-window computation; a reset or another frame shape starts over."""

import torch
from helpers import live_batch, tiny_config

from lerobot_policy_neon.modeling_neon import NeonPolicy


def _policy(**kw) -> NeonPolicy:
    torch.manual_seed(0)
    return NeonPolicy(tiny_config(n_obs_frames=4, frame_stride=1, noise_seed=0, **kw)).eval()


def _frames(n: int, b: int = 1):
    g = torch.Generator().manual_seed(3)
    return [torch.rand(b, 3, 64, 64, generator=g) for _ in range(n)]


def _step(policy, frame, b: int = 1):
    obs = live_batch(b=b)
    obs["observation.images.ego_view"] = frame
    return policy.predict_action_chunk(obs)


def test_streamed_chunks_equal_the_full_window_and_each_frame_is_encoded_once():
    policy = _policy()
    assert policy.model.streams_frames
    calls = []
    encode = policy.model.backbone.encode_frames
    policy.model.backbone.encode_frames = lambda x: (calls.append(len(x)), encode(x))[1]
    frames = _frames(6)
    policy.reset()
    streamed = [_step(policy, f) for f in frames]
    assert calls == [1] * 6  # one new frame per call (the padded first window repeats one frame)
    for t in range(len(frames)):
        window = [frames[max(0, t - k)] for k in (3, 2, 1, 0)]  # oldest first, the first one repeated
        obs = live_batch(b=1)
        obs["observation.images.ego_view"] = torch.stack(window, dim=1)  # (B, T, C, H, W): no stream
        torch.testing.assert_close(streamed[t], policy.predict_action_chunk(obs), atol=1e-5, rtol=1e-5)


def test_reset_and_a_new_frame_shape_start_a_new_window():
    policy = _policy()
    frames = _frames(4)
    policy.reset()
    for f in frames:
        _step(policy, f)
    policy.reset()
    after_reset = _step(policy, frames[-1])
    fresh = _policy()
    fresh.reset()
    torch.testing.assert_close(after_reset, _step(fresh, frames[-1]))  # nothing kept from before
    two = torch.cat([frames[0], frames[1]])  # batch of 2: not the window's shape
    chunk = _step(policy, two, b=2)
    assert len(policy._frames) == 4 and all(f.frame.shape[0] == 2 for f in policy._frames.picked())
    fresh.reset()
    torch.testing.assert_close(chunk, _step(fresh, two, b=2))


def test_select_action_streams_too():
    policy = _policy()
    calls = []
    encode = policy.model.backbone.encode_frames
    policy.model.backbone.encode_frames = lambda x: (calls.append(len(x)), encode(x))[1]
    policy.reset()
    obs = live_batch(b=1)
    for f in _frames(policy.config.n_action_steps + 1):
        obs["observation.images.ego_view"] = f
        policy.select_action(dict(obs))
    # two chunks: the first window (1 frame), the second (its 4 frames, none encoded before)
    assert calls == [1, 4]

"""Streaming encoding (model/frame_memo.py): a frame goes through the backbone once, whoever sends it
again in a later window (the policy's own live window, a `neon serve` session, a NeonClient's whole
windows). Chunks equal the full-window computation; a reset, another camera or another frame shape
encodes afresh."""

import base64
import re

import httpx
import numpy as np
import pytest
import torch
from helpers import live_batch, tiny_config
from serving_helpers import CAM, frame, save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.client import NeonClient
from lerobot_policy_neon.serving.server import PolicyWorker, build_app


def _policy(**kw) -> NeonPolicy:
    torch.manual_seed(0)
    return NeonPolicy(tiny_config(n_obs_frames=4, frame_stride=1, noise_seed=0, **kw)).eval()


def _frames(n: int, b: int = 1, seed: int = 3):
    g = torch.Generator().manual_seed(seed)
    return [torch.rand(b, 3, 64, 64, generator=g) for _ in range(n)]


def _step(policy, frame, b: int = 1):
    obs = live_batch(b=b)
    obs[CAM] = frame
    return policy.predict_action_chunk(obs)


def _count_encodes(policy) -> list[int]:
    calls = []
    encode = policy.model.backbone.encode_frames
    policy.model.backbone.encode_frames = lambda x: (calls.append(len(x)), encode(x))[1]
    return calls


def test_streamed_chunks_equal_the_full_window_and_each_frame_is_encoded_once():
    policy, reference = _policy(), _policy()
    assert policy.model.streams_frames
    calls = _count_encodes(policy)
    frames = _frames(6)
    policy.reset()
    streamed = [_step(policy, f) for f in frames]
    assert calls == [1] * 6  # one new frame per call (the padded first window repeats one frame)
    for t in range(len(frames)):
        window = [frames[max(0, t - k)] for k in (3, 2, 1, 0)]  # oldest first, the first one repeated
        obs = live_batch(b=1)
        obs[CAM] = torch.stack(window, dim=1)  # (B, T, C, H, W), as a dataset or a server sends it
        reference.model.frame_memo.clear()  # the whole window through the backbone,
        reference.model.keys_ahead = False  # and through the head's own key/value projection
        torch.testing.assert_close(streamed[t], reference.predict_action_chunk(obs), atol=1e-5, rtol=1e-5)


def test_whole_windows_sent_again_reuse_the_frames_they_share():
    policy = _policy()
    calls = _count_encodes(policy)
    frames = _frames(6)
    for t in range(3, 6):
        obs = live_batch(b=1)
        obs[CAM] = torch.stack(frames[t - 3 : t + 1], dim=1)
        policy.predict_action_chunk(obs)
    assert calls == [4, 1, 1]
    two = live_batch(b=2)  # a micro-batch of two callers' windows: only the unseen frames
    two[CAM] = torch.cat([torch.stack(frames[2:6], 1), torch.stack([*frames[3:6], _frames(1, seed=9)[0]], 1)])
    policy.predict_action_chunk(two)
    assert calls == [4, 1, 1, 1]


def test_reset_another_camera_and_a_new_frame_shape_encode_afresh():
    policy = _policy()
    calls = _count_encodes(policy)
    frames = _frames(4)
    policy.reset()
    for f in frames:
        _step(policy, f)
    policy.reset()
    assert len(policy.model.frame_memo) == 0
    after_reset = _step(policy, frames[-1])
    assert calls[-1] == 1  # encoded again although it was seen before the reset
    fresh = _policy()
    fresh.reset()
    torch.testing.assert_close(after_reset, _step(fresh, frames[-1]))  # nothing kept from before
    other_camera = _frames(1, seed=7)[0]
    _step(policy, other_camera)
    assert calls[-1] == 1  # the new camera's frame; the window's older frames are kept
    two = torch.cat([frames[0], frames[1]])  # batch of 2: not the window's shape, a new window
    chunk = _step(policy, two, b=2)
    assert len(policy._frames) == 4 and all(f.shape[0] == 2 for f in policy._frames.picked())
    fresh.reset()
    torch.testing.assert_close(chunk, _step(fresh, two, b=2))


def test_training_mode_forgets_the_kept_features():
    policy = _policy()
    _step(policy, _frames(1)[0])
    assert len(policy.model.frame_memo) == 1
    policy.train()
    assert len(policy.model.frame_memo) == 0


def test_new_weights_loaded_in_eval_mode_forget_the_kept_features():
    policy, other = _policy(), _policy()
    torch.manual_seed(1)
    for p in other.model.token_proj.parameters():
        p.data.normal_()
    frame = _frames(1)[0]
    _step(policy, frame)
    policy.load_state_dict(other.state_dict())  # still in eval mode: the kept projections are stale
    other.model.frame_memo.clear()
    torch.testing.assert_close(_step(policy, frame), _step(other, frame))


def test_weights_made_under_inference_mode_stream_too():
    """lerobot-eval runs the policy under torch.inference_mode: a backbone built there (a policy
    trained from the feature cache builds it on its first live frames) has inference-tensor weights."""
    with torch.inference_mode():
        policy = _policy()
        calls = _count_encodes(policy)
        policy.reset()
        for f in _frames(3):
            _step(policy, f)
    assert calls == [1, 1, 1]


def test_select_action_streams_too():
    policy = _policy()
    calls = _count_encodes(policy)
    policy.reset()
    obs = live_batch(b=1)
    for f in _frames(policy.config.n_action_steps + 1):
        obs[CAM] = f
        policy.select_action(dict(obs))
    # two chunks: the first window (1 frame), the second (its 4 frames, none encoded before)
    assert calls == [1, 4]


def _frames_metric(server) -> dict[str, float]:
    text = httpx.get(f"{server.url}/metrics").text
    return {m[0]: float(m[1]) for m in re.findall(r'^neon_frames_total\{how="(\w+)"\} (\S+)$', text, re.M)}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    ckpt = save_tiny_checkpoint(tmp_path_factory.mktemp("ckpt"))
    with ServerThread(build_app(PolicyWorker(*load_policy(ckpt), str(ckpt)))) as s:
        yield s


def test_serve_sessions_and_client_windows_encode_each_new_frame_once(server):
    """Over real HTTP on loopback: single frames in a session, then NeonClient's whole JPEG windows."""
    httpx.post(f"{server.url}/reset")
    before = _frames_metric(server)
    for seed in range(6):
        img = frame(seed)
        cam = {"encoding": "raw", "data": base64.b64encode(img.tobytes()).decode(), "shape": list(img.shape)}
        doc = {
            "task": "reach the red marker",
            "session": "a",
            "observation": {CAM: cam, "observation.state": [0.1] * 17},
        }
        assert httpx.post(f"{server.url}/predict", json=doc, timeout=30).status_code == 200
    after = _frames_metric(server)
    assert after["encoded"] - before["encoded"] == 6  # one per request: the window's others are kept
    assert after["reused"] - before["reused"] == 6 * 4 - 6
    client = NeonClient(server.url, task="reach the red marker", timeout_s=30)
    for seed in range(10, 15):  # each request carries the client's whole 4-frame window as JPEG
        client.predict_chunk({CAM: frame(seed)}, np.full(17, 0.1))
    done = _frames_metric(server)
    assert done["encoded"] - after["encoded"] == 5

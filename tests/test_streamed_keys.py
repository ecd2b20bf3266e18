"""The golf head's keys and values of streamed image tokens, computed frame by frame
(model/streamed_keys.py): chunks equal those of projecting the whole memory, whatever the
instruction, batch or extra tokens; each call computes them for its new frames only; new weights
or a mechanism that does not factorise fall back to the plain projection."""

import pytest
import torch
from helpers import live_batch, tiny_config
from serving_helpers import CAM

from lerobot_policy_neon.modeling_neon import NeonPolicy


def _policy(**kw) -> NeonPolicy:
    """Fusion and head weights moved off their zero initialisation, so FiLM scales and shifts."""
    torch.manual_seed(0)
    policy = NeonPolicy(tiny_config(n_obs_frames=4, frame_stride=1, **kw)).eval()
    for p in [*policy.model.fusion.parameters(), *policy.model.head.parameters()]:
        p.data.add_(0.1 * torch.randn_like(p))
    return policy


def _windows(n: int, b: int = 1, seed: int = 3) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    frames = [torch.rand(b, 3, 64, 64, generator=g) for _ in range(n + 3)]
    return [torch.stack(frames[t : t + 4], dim=1) for t in range(n)]  # (B, T, C, H, W) sliding windows


def _chunk(policy, window, tasks: list[str]) -> torch.Tensor:
    obs = live_batch(b=len(tasks))
    obs[CAM], obs["task"] = window, tasks
    return policy.predict_action_chunk(obs)


def _plain(**kw) -> NeonPolicy:
    """The same weights as `_policy(**kw)`, projecting the whole memory in the head."""
    policy = _policy(**kw)
    policy.model.keys_ahead = False
    return policy


@pytest.mark.parametrize(
    "extra",
    [{}, {"use_eef_state": True}, {"sentence_token": True}],
    ids=["image+words", "with_eef_token", "with_sentence_token"],
)
def test_streamed_keys_give_the_chunks_of_the_whole_memory(extra):
    fast, plain = _policy(**extra), _plain(**extra)
    assert fast.model.keys_ahead
    calls = [
        *((w, ["reach the red marker"]) for w in _windows(3)),
        (_windows(1, seed=3)[0], ["push the blue block"]),  # same frames, other words
        # a micro-batch of two callers whose instructions differ in length (padding)
        (_windows(1, b=2, seed=5)[0], ["reach the red marker", "push the blue block to the left of the cup"]),
    ]
    for window, tasks in calls:
        chunk = _chunk(fast, window, tasks)
        assert chunk.abs().max() > 0.1
        torch.testing.assert_close(chunk, _chunk(plain, window, tasks), atol=1e-5, rtol=1e-5)
    assert fast.model.streamed_keys.frames.reused > 0  # the comparison covered kept keys, not only fresh ones


def test_each_call_computes_keys_for_its_new_frames_only():
    policy = _policy()
    memo = policy.model.streamed_keys.frames
    for window in _windows(4):
        _chunk(policy, window, ["reach the red marker"])
    assert (memo.encoded, memo.reused) == (4 + 3, 3 * 3)  # the first window's 4, then one per call
    _chunk(policy, _windows(1)[0], ["push the blue block"])
    assert memo.encoded == 4 + 3 + 4  # other words: every frame's keys again


def test_new_head_weights_loaded_in_eval_mode_are_used():
    policy, other = _policy(), _plain()
    for p in other.model.head.parameters():
        p.data.add_(0.1 * torch.randn_like(p))
    window = _windows(1)[0]
    _chunk(policy, window, ["reach the red marker"])
    policy.load_state_dict(other.state_dict())  # still in eval mode: the kept keys are stale
    torch.testing.assert_close(
        _chunk(policy, window, ["reach the red marker"]), _chunk(other, window, ["reach the red marker"])
    )


@pytest.mark.parametrize("kw", [{"language_fusion": "query+film+xattn"}, {"head_type": "flow"}])
def test_mechanisms_that_do_not_factorise_project_the_whole_memory(kw):
    assert not NeonPolicy(tiny_config(**kw)).model.keys_ahead

"""Chunked sim rollouts with simulated inference latency, and the seam metrics (real MuJoCo)."""

import numpy as np
import pytest
import torch
from helpers import features

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.evaluation.chunked_rollout import Rollout, rollout_episode, smoothness
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors
from lerobot_policy_neon.sim.env import NeonG1Env


def _stats(dim=17):
    ones, zeros = np.ones(dim, np.float32), np.zeros(dim, np.float32)
    return {k: {"mean": zeros, "std": ones * 0.3} for k in ("observation.state", "action")}


@pytest.fixture(scope="module")
def setup():
    torch.manual_seed(0)
    inp, out = features(cams=("observation.images.ego_view",))
    cfg = NeonConfig(
        backbone="tiny:torchvision",
        image_size=64,
        hidden_dim=64,
        n_heads=4,
        device="cpu",
        input_features=inp,
        output_features=out,
    )
    policy = NeonPolicy(cfg).eval()
    pre, post = make_neon_pre_post_processors(cfg, _stats())
    env = NeonG1Env(task="reach", image_size=64)
    yield policy, pre, post, env
    env.close()


def test_chunks_switch_on_schedule(setup):
    r = rollout_episode(*setup, seed=0, delay=2, horizon=8, rtc=False)
    # the first chunk runs 8 steps, every later one 6 (it starts at its step `delay`)
    assert r.boundaries[:3] == [8, 14, 20] and r.actions.shape[1] == 17


def test_rtc_prefix_blending_shrinks_the_jump_at_chunk_boundaries(setup):
    plain = smoothness([rollout_episode(*setup, seed=s, delay=2, horizon=8, rtc=False) for s in (0, 1)], 10)
    rtc = smoothness([rollout_episode(*setup, seed=s, delay=2, horizon=8, rtc=True) for s in (0, 1)], 10)
    assert plain["boundaries"] == rtc["boundaries"] > 4
    assert rtc["boundary_jump_rad"] < 0.5 * plain["boundary_jump_rad"]
    assert rtc["rms_jerk_rad_s3"] < plain["rms_jerk_rad_s3"]


def test_bad_schedule_is_refused(setup):
    with pytest.raises(ValueError, match="delay"):
        rollout_episode(*setup, seed=0, delay=8, horizon=8, rtc=False)


def test_smoothness_separates_seams_from_steps_inside_chunks():
    actions = np.zeros((10, 2))
    actions[5:] = 1.0  # one jump of sqrt(2) exactly at the boundary
    m = smoothness([Rollout(actions, [5])], fps=10)
    assert m["boundary_jump_rad"] == pytest.approx(np.sqrt(2)) and m["inside_step_rad"] == 0.0

"""The evaluation actor runs a checkpoint as lerobot-eval does, autocast included when it asks."""

import json

import numpy as np
import torch
from serving_helpers import save_tiny_checkpoint

from lerobot_policy_neon.evaluation.policy_actor import PolicyActor
from lerobot_policy_neon.sim.env import NeonG1Env


def test_a_use_amp_checkpoint_acts_under_autocast_and_returns_float32(tmp_path):
    torch.set_num_threads(1)
    fp32 = save_tiny_checkpoint(tmp_path / "fp32")
    amp = save_tiny_checkpoint(tmp_path / "amp")  # the same weights (seeded)
    config = json.loads((amp / "config.json").read_text())
    config["use_amp"] = True  # what `lerobot-train --policy.use_amp=true` saves
    (amp / "config.json").write_text(json.dumps(config))
    env = NeonG1Env(task="touch_object", image_size=64)
    actions = {}
    for name, ckpt in (("fp32", fp32), ("amp", amp)):
        actor = PolicyActor(str(ckpt))
        obs, _ = env.reset(seed=5000)
        actor.reset(env)
        actions[name] = actor.act(env, obs)
    env.close()
    assert actions["amp"].dtype == np.float32
    # bfloat16 matmuls: close to the fp32 action, not equal to it
    np.testing.assert_allclose(actions["amp"], actions["fp32"], atol=0.05)
    assert not np.array_equal(actions["amp"], actions["fp32"])

"""`compile_head=true`: the torch.compile'd decoder gives the eager decoder's chunks, and the state
dict (hence checkpoints) does not change."""

import torch
from helpers import live_batch, tiny_config

from lerobot_policy_neon.modeling_neon import NeonPolicy


def test_compiled_golf_head_matches_eager_and_keeps_the_state_dict():
    torch.manual_seed(0)
    eager = NeonPolicy(tiny_config(noise_seed=0)).eval()
    compiled = NeonPolicy(tiny_config(noise_seed=0, compile_head=True)).eval()
    assert compiled.state_dict().keys() == eager.state_dict().keys()
    compiled.load_state_dict(eager.state_dict())
    batch = live_batch(b=1)
    torch.testing.assert_close(
        compiled.predict_action_chunk(dict(batch)), eager.predict_action_chunk(dict(batch))
    )
    assert compiled.model.head.forward is not type(compiled.model.head).forward.__get__(compiled.model.head)

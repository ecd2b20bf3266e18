"""Flow-matching DiT head and real-time chunking (RTC)."""

import pytest
import torch
from helpers import live_batch, tiny_config
from lerobot.policies.rtc.configuration_rtc import RTCConfig
from lerobot.policies.rtc.modeling_rtc import RTCProcessor
from lerobot.rollout.inference.rtc import supports_rtc_inference

from lerobot_policy_neon.model.flow import FlowHead
from lerobot_policy_neon.model.golf import GolfHead
from lerobot_policy_neon.modeling_neon import NeonPolicy

D, H, A, B = 64, 8, 2, 64


def _bimodal_chunks(g: torch.Generator) -> torch.Tensor:
    """Half the demonstrations go one way (+1), half the other (-1), from the same observation."""
    sign = torch.where(torch.rand(B, generator=g) < 0.5, -1.0, 1.0)
    return sign[:, None, None].expand(B, H, A).clone()


def _fit(head, steps=250):
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    memory, mask, cond = torch.zeros(B, 3, D), torch.ones(B, 3, dtype=torch.bool), torch.zeros(B, D)
    opt = torch.optim.AdamW(head.parameters(), 1e-3)
    for _ in range(steps):
        loss = head.loss(memory, mask, cond, _bimodal_chunks(g), None).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return head.eval(), (memory, mask, cond)


@pytest.fixture(scope="module")
def bimodal_flow():
    return _fit(FlowHead(D, H, A, n_layers=2, n_heads=4))


def test_flow_head_samples_both_modes_where_regression_averages(bimodal_flow):
    flow, ctx = bimodal_flow
    golf, _ = _fit(GolfHead(D, H, A, n_heads=4, n_blocks=2, n_xattn_layers=1))
    with torch.no_grad():
        flow_mean = flow.sample(*ctx, generator=torch.Generator().manual_seed(1)).mean((1, 2))
        golf_mean = golf.sample(*ctx).mean((1, 2))
    near_plus, near_minus = (flow_mean - 1).abs() < 0.3, (flow_mean + 1).abs() < 0.3
    assert near_plus.float().mean() > 0.25 and near_minus.float().mean() > 0.25
    assert (near_plus | near_minus).float().mean() > 0.9
    assert golf_mean.abs().max() < 0.5  # the regression head predicts the mean of the two modes


def test_rtc_reproduces_the_left_over_prefix_at_frozen_steps(bimodal_flow):
    flow, ctx = bimodal_flow
    flow.rtc_processor = RTCProcessor(RTCConfig(execution_horizon=6))
    prefix = torch.ones(H, A)  # the previous chunk committed to the +1 mode
    try:
        with torch.no_grad():
            guided = flow.sample(*ctx, inference_delay=3, prev_chunk_left_over=prefix)
            free = flow.sample(*ctx)
    finally:
        flow.rtc_processor = None
    assert (guided[:, :3] - 1).abs().max() < 0.1
    assert (free[:, :3] - 1).abs().mean() > 0.5  # without the prefix about half the samples go to -1
    assert (guided.mean((1, 2)) > 0).all()  # the continuation stays in the committed mode


def test_golf_rtc_blend_keeps_the_prefix_then_hands_over_to_the_new_chunk():
    torch.manual_seed(0)
    policy = NeonPolicy(tiny_config()).eval()
    batch = live_batch()
    new = policy.predict_action_chunk(dict(batch))
    prefix = torch.full((10, 17), 0.5)
    policy.reset()
    out = policy.predict_action_chunk(
        dict(batch), inference_delay=3, prev_chunk_left_over=prefix, execution_horizon=8
    )
    assert torch.allclose(out[:, :3], prefix[:3].expand(2, -1, -1))
    assert torch.allclose(out[:, 8:], new[:, 8:])
    mid = (out[:, 3:8] - new[:, 3:8]) / (0.5 - new[:, 3:8])  # blend weight per step, decaying
    w = mid.mean((0, 2))
    assert (w[1:] < w[:-1]).all() and 0 < w[-1] < w[0] < 1


def test_fixed_noise_seed_makes_the_flow_policy_deterministic():
    batch = live_batch()
    seeded = NeonPolicy(tiny_config(head_type="flow", noise_seed=3)).eval()
    a1 = seeded.predict_action_chunk(dict(batch))
    seeded.reset()
    assert torch.equal(a1, seeded.predict_action_chunk(dict(batch)))
    free = NeonPolicy(tiny_config(head_type="flow")).eval()
    assert not torch.equal(free.predict_action_chunk(dict(batch)), free.predict_action_chunk(dict(batch)))


def test_flow_policy_trains_and_offers_lerobot_rtc():
    torch.manual_seed(0)
    policy = NeonPolicy(tiny_config(head_type="flow"))
    assert supports_rtc_inference(policy)
    batch = live_batch(b=4)
    batch = {
        k: (v[:, None].expand(-1, 4, -1, -1, -1) if k.startswith("observation.images") else v)
        for k, v in batch.items()
    }
    batch["action"] = torch.randn(4, 16, 17)
    loss, info = policy(batch)
    loss.backward()
    grads = [p.grad for p in policy.model.head.parameters() if p.requires_grad]
    assert torch.isfinite(loss) and all(g is not None for g in grads)
    policy.config.rtc_config = RTCConfig(execution_horizon=8)
    policy.init_rtc_processor()  # what lerobot-rollout --inference.type=rtc does
    assert policy.model.head.rtc_processor is policy.rtc_processor is not None


def test_context_keys_and_values_are_computed_once_per_chunk_and_change_nothing():
    torch.manual_seed(0)
    head = FlowHead(D, H, A, n_layers=2, n_heads=4, num_steps=4).eval()
    memory, mask, cond = torch.randn(2, 5, D), torch.ones(2, 5, dtype=torch.bool), torch.randn(2, D)
    mask[1, 3:] = False
    projected = []
    for block in head.blocks:
        block.attn2.to_k.register_forward_hook(lambda m, i, o: projected.append(m.kept is None))
    noise = torch.randn(2, H, A)
    with torch.no_grad():
        kept = head.sample(memory, mask, cond, noise=noise)
        assert projected == [False] * 8  # 2 layers x 4 steps, every one served from what was kept
        context, bias = head._context(memory, mask, cond)
        stepwise = torch.zeros_like(noise) + noise
        for step in range(4):  # LeRobot's Euler loop by hand, projecting the context at every step
            t = torch.full((2,), 1 - step / 4)
            stepwise = stepwise - 0.25 * head.velocity(stepwise, t, context, bias, cond)
    assert projected[8:] == [True] * 8
    torch.testing.assert_close(kept, stepwise)

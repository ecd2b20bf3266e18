"""Flow-matching DiT action head (``head_type="flow"``), built from diffusers blocks.

Each of the chunk_size action steps is a token (noisy action + learned step embedding). diffusers
``BasicTransformerBlock``s self-attend over the chunk, cross-attend to the backbone tokens and the
modality tokens (proprio, ...), and are modulated by adaptive RMS-norm on the flow time embedding
(diffusers ``Timesteps`` + ``TimestepEmbedding``) plus the proprio token.

Flow matching follows LeRobot's openpi convention: t=1 is noise, t=0 the action chunk,
``x_t = t * noise + (1 - t) * action``, the network predicts the velocity ``noise - action``, training
times are Beta(1.5, 1) distributed, and sampling is LeRobot's forward-Euler loop from t=1 to t=0
(GR00T's 4 steps by default), with LeRobot's real-time-chunking guidance hook. Every Euler step of
one chunk attends to the same context, so its cross-attention keys and values are computed once per
chunk (`ContextProjection`), not once per step.
"""

from __future__ import annotations

from contextlib import contextmanager

import torch
from diffusers.models.attention import BasicTransformerBlock
from diffusers.models.embeddings import TimestepEmbedding, Timesteps
from lerobot.policies.common.flow_matching import euler_integrate, sample_time_beta
from lerobot.policies.rtc.configuration_rtc import RTCConfig
from lerobot.policies.rtc.modeling_rtc import RTCProcessor
from torch import Tensor, nn

from .losses import chunk_mse

TIME_SCALE = 1000.0  # flow time in [0, 1] is embedded like a diffusion step index in [0, 1000]


class ContextProjection(nn.Linear):
    """A cross-attention key or value projection (diffusers' `to_k` / `to_v`, the same parameters
    and state-dict names) that returns its kept output when handed the very context tensor it was
    kept for (`FlowHead.keeping_context`); any other input is projected as usual."""

    kept: tuple[Tensor, Tensor] | None = None

    @classmethod
    def over(cls, linear: nn.Linear) -> ContextProjection:
        """A ContextProjection sharing `linear`'s parameters (made on the meta device: no RNG drawn)."""
        new = cls(linear.in_features, linear.out_features, bias=linear.bias is not None, device="meta")
        new.weight, new.bias = linear.weight, linear.bias
        return new

    def forward(self, x: Tensor) -> Tensor:
        if self.kept is not None and x is self.kept[0]:
            return self.kept[1]
        return super().forward(x)


class FlowHead(nn.Module):
    def __init__(
        self,
        dim: int,
        chunk_size: int,
        action_dim: int,
        *,
        n_layers: int = 2,
        n_heads: int = 8,
        mlp_ratio: int = 2,
        dropout: float = 0.0,
        num_steps: int = 4,
        time_beta: tuple[float, float] = (1.5, 1.0),
    ):
        super().__init__()
        self.chunk_size, self.action_dim, self.num_steps = chunk_size, action_dim, num_steps
        self.time_beta = time_beta
        self.action_in = nn.Linear(action_dim, dim)
        self.step_embed = nn.Parameter(torch.randn(chunk_size, dim) * 0.02)
        self.time_proj = Timesteps(256, flip_sin_to_cos=True, downscale_freq_shift=0)
        self.time_embed = TimestepEmbedding(256, dim)
        self.blocks = nn.ModuleList(
            BasicTransformerBlock(
                dim,
                n_heads,
                dim // n_heads,
                dropout=dropout,
                cross_attention_dim=dim,
                activation_fn="gelu-approximate",
                norm_type="ada_norm_continuous",
                ada_norm_continous_conditioning_embedding_dim=dim,
                norm_elementwise_affine=False,
                ff_inner_dim=mlp_ratio * dim,
            )
            for _ in range(n_layers)
        )
        for block in self.blocks:
            block.attn2.to_k = ContextProjection.over(block.attn2.to_k)
            block.attn2.to_v = ContextProjection.over(block.attn2.to_v)
        self.norm_out = nn.RMSNorm(dim)
        self.action_out = nn.Linear(dim, action_dim)
        self.rtc_processor = None  # set by the policy when RTC is configured

    @contextmanager
    def keeping_context(self, context: Tensor):
        """Within: the cross-attention keys and values of `context`, computed once here, serve every
        velocity call that attends to it."""
        projections = [p for block in self.blocks for p in (block.attn2.to_k, block.attn2.to_v)]
        for p in projections:
            p.kept = (context, nn.Linear.forward(p, context))
        try:
            yield
        finally:
            for p in projections:
                p.kept = None

    def velocity(self, x_t: Tensor, time: Tensor, memory: Tensor, bias: Tensor, cond: Tensor) -> Tensor:
        """x_t (B, H, A), time (B,), context memory (B, N, dim) + additive mask bias (B, 1, N)."""
        temb = self.time_embed(self.time_proj(time * TIME_SCALE).to(x_t.dtype)) + cond
        h = self.action_in(x_t) + self.step_embed
        for block in self.blocks:
            h = block(
                h,
                encoder_hidden_states=memory,
                encoder_attention_mask=bias,
                added_cond_kwargs={"pooled_text_emb": temb},
            )
        return self.action_out(self.norm_out(h))

    @staticmethod
    def _context(memory: Tensor, memory_mask: Tensor, cond: Tensor) -> tuple[Tensor, Tensor]:
        """Cross-attention context: backbone tokens + the modality token; masked keys get -inf bias."""
        context = torch.cat([memory, cond[:, None]], dim=1)
        keep = torch.cat([memory_mask, memory_mask.new_ones(memory_mask.shape[0], 1)], dim=1)
        bias = torch.zeros(keep.shape, dtype=context.dtype, device=context.device)
        bias = bias.masked_fill(~keep, torch.finfo(context.dtype).min)[:, None]
        return context, bias

    def loss(
        self,
        memory: Tensor,
        memory_mask: Tensor,
        cond: Tensor,
        actions: Tensor,
        pad_mask: Tensor | None,
        dim_mask: Tensor | None = None,
    ) -> Tensor:
        """Velocity-matching MSE over real (non-padded) chunk steps and valid columns; per sample (B,)."""
        b = actions.shape[0]
        noise = torch.randn_like(actions)
        alpha, beta = self.time_beta
        t = sample_time_beta(b, actions.device, alpha=alpha, beta=beta, scale=0.999, offset=0.001)
        x_t = t[:, None, None] * noise + (1 - t[:, None, None]) * actions
        context, bias = self._context(memory, memory_mask, cond)
        sq_err = (self.velocity(x_t, t, context, bias, cond) - (noise - actions)).square()
        return chunk_mse(sq_err, pad_mask, dim_mask)

    def sample(
        self,
        memory: Tensor,
        memory_mask: Tensor,
        cond: Tensor,
        *,
        noise: Tensor | None = None,
        generator: torch.Generator | None = None,
        inference_delay: int | None = None,
        prev_chunk_left_over: Tensor | None = None,
        execution_horizon: int | None = None,
    ) -> Tensor:
        """Integrate the velocity field from noise (t=1) to an action chunk (t=0)."""
        b = memory.shape[0]
        if noise is None:
            shape = (b, self.chunk_size, self.action_dim)
            noise = torch.randn(shape, generator=generator, device=generator.device if generator else None)
            noise = noise.to(memory.device)
        context, bias = self._context(memory, memory_mask, cond)
        if prev_chunk_left_over is not None:  # (T, A) or (1, T, A) as lerobot-rollout passes it
            prev = prev_chunk_left_over if prev_chunk_left_over.ndim == 3 else prev_chunk_left_over[None]
            prev_chunk_left_over = prev.to(noise).expand(b, -1, -1)
        # A left-over prefix asks for RTC; LeRobot's default RTCConfig unless one is configured.
        rtc = self.rtc_processor or (RTCProcessor(RTCConfig()) if prev_chunk_left_over is not None else None)
        rtc_on = rtc is not None and rtc.rtc_config.enabled and prev_chunk_left_over is not None
        with self.keeping_context(context):
            return euler_integrate(
                lambda x_t, t: self.velocity(x_t, t, context, bias, cond),
                noise,
                self.num_steps,
                rtc_processor=rtc,
                rtc_enabled=rtc_on,
                inference_delay=inference_delay,
                prev_chunk_left_over=prev_chunk_left_over,
                execution_horizon=execution_horizon,
            )

"""Real-time chunking for a deterministic head: blend the previous chunk's left-over prefix in.

Flow heads get RTC through LeRobot's guided sampling (``RTCProcessor.denoise_step``); a regression
head has no sampling loop to guide, so its nearest equivalent is to inpaint the prefix directly with
the same prefix weights (1 on the steps executed while inferring, decaying to 0 at the execution
horizon).
"""

from __future__ import annotations

from lerobot.policies.rtc.configuration_rtc import RTCConfig
from lerobot.policies.rtc.modeling_rtc import RTCProcessor
from torch import Tensor


def blend_prefix(
    chunk: Tensor,
    prev: Tensor,
    inference_delay: int,
    execution_horizon: int | None,
    rtc: RTCProcessor | None = None,
) -> Tensor:
    """chunk (B, H, A); prev (B, T, A) or (T, A), zero-padded or cut to H -> blended chunk."""
    rtc = rtc or RTCProcessor(RTCConfig())
    if prev.ndim == 2:
        prev = prev[None].expand(chunk.shape[0], -1, -1)
    horizon = min(execution_horizon or rtc.rtc_config.execution_horizon, prev.shape[1], chunk.shape[1])
    steps = min(prev.shape[1], chunk.shape[1])
    padded = chunk.clone()
    padded[:, :steps, : prev.shape[2]] = prev[:, :steps].to(chunk)
    w = rtc.get_prefix_weights(inference_delay, horizon, chunk.shape[1]).to(chunk)[None, :, None]
    return w * padded + (1 - w) * chunk

"""Whether CPU autocast (`--policy.use_amp=true` on `device=cpu`) runs bfloat16 in hardware.

Without AVX-512 BF16 or AMX, PyTorch emulates bfloat16 matmuls, and autocast makes training far
slower instead of faster (figures on an AVX2-only EPYC: docs/benchmarks.md, bfloat16 autocast
training).
"""

from __future__ import annotations

import logging

import torch

logger = logging.getLogger(__name__)


def cpu_bfloat16_is_native() -> bool:
    return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())


def warn_if_cpu_autocast_is_emulated(use_amp: bool, device: str | None) -> None:
    """Log a warning when bfloat16 autocast would run emulated on this CPU."""
    if not (use_amp and str(device).startswith("cpu")) or cpu_bfloat16_is_native():
        return
    logger.warning(
        "NeonConfig.use_amp=True on a CPU without AVX-512 BF16 or AMX: bfloat16 matmuls are emulated "
        "here, tens to hundreds of times slower than float32; expected a CPU with avx512_bf16 or "
        "amx_bf16 (see /proc/cpuinfo), or pass --policy.use_amp=false"
    )

"""The chunk regression loss both heads share."""

from __future__ import annotations

from torch import Tensor


def chunk_mse(sq_err: Tensor, pad_mask: Tensor | None, dim_mask: Tensor | None = None) -> Tensor:
    """Mean of a (B, H, A) squared error over the valid action columns (`dim_mask` (B, A), 1 = valid:
    a data-soup source without that joint has 0) and the real, non-padded chunk steps; per sample (B,)."""
    if dim_mask is None:
        err = sq_err.mean(-1)
    else:
        w = dim_mask.to(sq_err.dtype)[:, None, :]
        err = (sq_err * w).sum(-1) / w.sum(-1).clamp_min(1.0)
    valid = (~pad_mask).to(err.dtype) if pad_mask is not None else err.new_ones(err.shape)
    return (err * valid).sum(-1) / valid.sum(-1).clamp_min(1.0)

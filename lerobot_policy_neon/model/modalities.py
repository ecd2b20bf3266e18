"""Encoders for the optional inputs beyond camera + instruction + proprioception: end-effector
state and a LiDAR point cloud (audio has its own module). Each enabled modality adds exactly one
token to the decoder's memory: its encoding, or a learned "absent" embedding when a sample lacks
it or it is dropped during training, so the fusion width never depends on what a request carries.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ..feature_keys import OBS_EEF, OBS_LIDAR

EEF_DIM = 14  # both hands: position (3) + quaternion wxyz (4), pelvis frame


class PointNetEncoder(nn.Module):
    """Shared per-point MLP, then a masked max-pool: invariant to point order, any N.
    Points are (x, y, z, intensity) rows; rows of all zeros are padding (masked)."""

    def __init__(self, d: int, range_m: float = 5.0, width: int = 128):
        super().__init__()
        self.range_m = range_m
        self.point_mlp = nn.Sequential(
            nn.Linear(4, width // 2),
            nn.GELU(),
            nn.Linear(width // 2, width),
            nn.GELU(),
            nn.Linear(width, width),
        )
        self.out = nn.Sequential(nn.Linear(width, d), nn.RMSNorm(d))

    def forward(self, points: Tensor) -> tuple[Tensor, Tensor]:
        """(B, N, 4) -> (B, d) and a (B,) flag: False where a cloud has no valid point."""
        valid = (points != 0).any(-1) & torch.isfinite(points).all(-1)
        x = torch.nan_to_num(points) / points.new_tensor([self.range_m] * 3 + [1.0])
        feats = self.point_mlp(x).masked_fill(~valid[..., None], float("-inf"))
        pooled = feats.max(dim=1).values
        has_points = valid.any(dim=1)
        return self.out(torch.where(has_points[:, None], pooled, torch.zeros_like(pooled))), has_points


class ModalityTokens(nn.Module):
    """One token per enabled modality (eef_state, lidar), with train-time dropout to its absent token."""

    def __init__(self, config, d: int):
        super().__init__()
        self.enabled = [
            m for m, on in (("eef_state", config.use_eef_state), ("lidar", config.use_lidar)) if on
        ]
        self.dropout = {"eef_state": config.eef_dropout, "lidar": config.lidar_dropout}
        self.required = set(config.required_modalities)
        if config.use_eef_state:
            self.eef = nn.Sequential(nn.Linear(EEF_DIM, d), nn.GELU(), nn.Linear(d, d), nn.RMSNorm(d))
        if config.use_lidar:
            self.lidar = PointNetEncoder(d, config.lidar_range_m)
        self.absent = nn.ParameterDict({m: nn.Parameter(torch.zeros(d)) for m in self.enabled})

    def __len__(self) -> int:
        return len(self.enabled)

    def _encode(self, name: str, value: Tensor) -> tuple[Tensor, Tensor]:
        if name == "eef_state":
            if value.shape[-1] != EEF_DIM:
                raise ValueError(
                    f"{OBS_EEF!r} has width {value.shape[-1]}, expected {EEF_DIM} (2 x xyz + wxyz)"
                )
            value = value[:, -1] if value.ndim == 3 else value
            return self.eef(value.float()), torch.ones(value.shape[0], dtype=torch.bool, device=value.device)
        value = value[:, -1] if value.ndim == 4 else value  # dataset windows: the current scan
        if value.ndim != 3 or value.shape[-1] != 4:
            raise ValueError(f"{OBS_LIDAR!r} has shape {tuple(value.shape)}, expected (batch, points, 4)")
        return self.lidar(value.float())

    def forward(self, batch: dict, b: int, device) -> Tensor:
        """(B, len(self), d) tokens."""
        tokens = []
        for name in self.enabled:
            key = OBS_EEF if name == "eef_state" else OBS_LIDAR
            value = batch.get(key)
            absent = self.absent[name][None].expand(b, -1)
            if value is None:
                if name in self.required:
                    raise KeyError(
                        f"observation is missing {key!r}, which this policy requires (required_modalities)"
                    )
                tokens.append(absent)
                continue
            enc, present = self._encode(name, value.to(device))
            if self.training and self.dropout[name] > 0:
                present = present & (torch.rand(b, device=device) >= self.dropout[name])
            tokens.append(torch.where(present[:, None], enc, absent))
        return torch.stack(tokens, dim=1)

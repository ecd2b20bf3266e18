"""`neon cache-features`: run the frozen backbone over a dataset once and store its features.

    neon cache-features --policy.type=neon --policy.backbone=torchvision:mobilenet_v2_s16 \\
        --dataset.repo_id=neon/sim_reach --dataset.root=data/sim_reach --output=cache/reach
    neon cache-features --policy.path=<checkpoint> --dataset.repo_id=... --output=...
    accelerate launch --num_processes 2 -m lerobot_policy_neon.cli cache-features ...   # data-parallel

Then train the decoder from it with the unchanged trainer:
    lerobot-train --policy.type=neon --policy.feature_cache=cache/reach \\
        --dataset.repo_id=neon/sim_reach --dataset.root=cache/reach/dataset ...
"""

import os
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser
from lerobot.configs.default import DatasetConfig
from lerobot.configs.policies import PreTrainedConfig


@dataclass
class CacheFeaturesConfig:
    dataset: DatasetConfig
    policy: PreTrainedConfig | None = None
    output: str | None = None  # default: <dataset root>_neon_cache
    batch_size: int = 16
    shard_size: int = 256
    store_dtype: str = "float16"
    # K augmented views per frame (random-resized crop + colour jitter, fixed per episode and view);
    # training then draws one of the 1 + K stored views per sample. Exact caching excludes live
    # augmentation, so this is how a cached run gets image augmentation.
    augment_views: int = 0

    def __post_init__(self):
        policy_path = parser.get_path_arg("policy")
        if policy_path:
            self.policy = PreTrainedConfig.from_pretrained(
                policy_path, cli_overrides=parser.get_cli_overrides("policy")
            )
            self.policy.pretrained_path = Path(policy_path)
        if self.policy is None or self.policy.type != "neon":
            raise ValueError(
                "neon cache-features needs a Neon policy: --policy.type=neon ... or --policy.path=..."
            )

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]


@parser.wrap()
def cache_features(cfg: CacheFeaturesConfig) -> Path:
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    from .feature_cache import build_feature_cache

    root = cfg.dataset.root
    meta = LeRobotDatasetMetadata(cfg.dataset.repo_id, root=root)
    root = root or meta.root
    rank, world = int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))
    if world > 1 and not torch.distributed.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        torch.distributed.init_process_group(backend)
    device = f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if torch.cuda.is_available() else "cpu"
    out = Path(cfg.output or f"{str(root).rstrip('/')}_neon_cache")
    path = build_feature_cache(
        cfg.policy,
        cfg.dataset.repo_id,
        root,
        out,
        batch_size=cfg.batch_size,
        shard_size=cfg.shard_size,
        store_dtype=cfg.store_dtype,
        rank=rank,
        world_size=world,
        device=device,
        augment_views=cfg.augment_views,
    )
    if rank == 0:
        print(
            f"feature cache: {path}\ntrain with: lerobot-train --policy.feature_cache={path} "
            f"--dataset.repo_id={cfg.dataset.repo_id} --dataset.root={path / 'dataset'} ..."
        )
    return path

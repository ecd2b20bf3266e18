"""Every preset in configs/ loads with LeRobot's own config loader and trains a step through
`lerobot-train --config_path`, its backbone swapped for the tiny twin of the same family."""

import json
from pathlib import Path

import pytest
from helpers import run_cli

pytestmark = pytest.mark.slow
PRESETS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.json"))
TWIN = {"torchvision:": "tiny:torchvision", "Qwen/Qwen2.5-VL": "tiny:qwen2_5_vl"}


def twin_of(backbone: str) -> str:
    return next(t for prefix, t in TWIN.items() if backbone.startswith(prefix))


@pytest.mark.parametrize("preset", PRESETS, ids=[p.stem for p in PRESETS])
def test_preset_trains_a_step(preset, toy_dataset, tmp_path):
    cfg = json.loads(preset.read_text())
    assert cfg["policy"]["type"] == "neon"
    run_cli(
        "lerobot-train",
        [
            f"--config_path={preset}",
            "--dataset.repo_id=neon/toy_g1",
            f"--dataset.root={toy_dataset}",
            f"--policy.backbone={twin_of(cfg['policy']['backbone'])}",
            "--policy.image_size=64",
            "--steps=1",
            "--save_freq=1",
            f"--output_dir={tmp_path / 'run'}",
            "--num_workers=0",
        ],
    )
    saved = json.loads(
        (tmp_path / "run" / "checkpoints" / "000001" / "pretrained_model" / "config.json").read_text()
    )
    assert saved["control_mode"] == cfg["policy"]["control_mode"]
    assert saved["n_obs_frames"] == cfg["policy"].get("n_obs_frames", 4)

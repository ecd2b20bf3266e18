import json

import numpy as np
import pytest
from helpers import run_cli, tiny_train_args

from lerobot_policy_neon.evaluation.open_loop import metrics

pytestmark = pytest.mark.slow


def test_metrics_equal_a_hand_computation():
    names = ["kLeftElbow.q", "kWaistYaw.q", "loco.vx"]
    truth = np.zeros((2, 3))
    pred = np.array([[1.0, 0.0, 2.0], [-1.0, 0.5, 0.0]])
    m = metrics(pred, truth, names)
    assert m["per_joint"]["kLeftElbow.q"] == {"mse": 1.0, "mae": 1.0, "unit": "rad"}
    assert m["per_joint"]["loco.vx"]["mse"] == 2.0 and m["per_joint"]["loco.vx"]["unit"] == "m/s"
    assert m["per_group"]["waist"] == {"mse": 0.125, "mae": 0.25}
    assert m["overall"]["mse"] == pytest.approx((1 + 4 + 1 + 0.25) / 6)
    assert set(m["per_group"]) == {"arms", "waist", "locomotion"}


def test_open_loop_cli_reports_and_plots(toy_dataset, tmp_path):
    run_cli("lerobot-train", tiny_train_args(toy_dataset, "neon/toy_g1", tmp_path / "train"))
    ckpt = tmp_path / "train" / "checkpoints" / "last" / "pretrained_model"
    out = tmp_path / "ol"
    run_cli(
        "neon",
        [
            "eval",
            "open-loop",
            f"--policy.path={ckpt}",
            "--dataset.repo_id=neon/toy_g1",
            f"--dataset.root={toy_dataset}",
            "--episodes",
            "0",
            "2",
            "--action-horizon",
            "8",
            f"--output-dir={out}",
        ],
    )
    report = json.loads((out / "open_loop.json").read_text())
    assert set(report["episodes"]) == {"0", "2"} and report["episodes"]["0"]["inference_points"][:2] == [0, 8]
    assert len(report["per_joint"]) == 17 and "locomotion" in report["per_group"]
    for ep in ("0", "2"):
        png = report["episodes"][ep]["plot"]
        assert png.endswith(".png") and (out / f"episode_{int(ep):03d}.png").stat().st_size > 10_000
    ep0 = report["episodes"]["0"]
    assert ep0["frames"] == 30 and np.isfinite(ep0["overall"]["mse"]) and ep0["overall"]["mse"] > 0

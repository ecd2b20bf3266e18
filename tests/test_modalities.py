"""Extra modalities: the point encoder is order- and padding-invariant, missing or dropped
modalities use their absent token (fusion width fixed), required ones fail clearly, the sim
provides them, and a policy trained with all of them runs with any subset missing."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from helpers import features, live_batch, run_process

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.evaluation.intervals import wilson
from lerobot_policy_neon.model.modalities import ModalityTokens, PointNetEncoder
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.sim.env import NeonG1Env

torch.manual_seed(0)


def _cloud(b=2, n=50, valid=30):
    pts = torch.randn(b, n, 4)
    pts[:, valid:] = 0.0  # padding rows
    return pts


def test_point_encoder_is_permutation_and_padding_invariant():
    enc = PointNetEncoder(32).eval()
    pts = _cloud()
    out, has = enc(pts)
    perm = pts[:, torch.randperm(pts.shape[1])]
    torch.testing.assert_close(enc(perm)[0], out)
    more_padding = torch.cat([pts, torch.zeros(2, 70, 4)], dim=1)  # a different N
    torch.testing.assert_close(enc(more_padding)[0], out)
    fewer = pts[:, :30]  # the valid points only
    torch.testing.assert_close(enc(fewer)[0], out)
    moved = pts.clone()
    moved[:, 0, :3] += 1.0  # a real point moves: the encoding changes
    assert not torch.allclose(enc(moved)[0], out)
    empty, has_empty = enc(torch.zeros(2, 10, 4))
    assert has.all() and not has_empty.any()


def _modality_cfg(**kw):
    inp, out = features()
    return NeonConfig(
        backbone="tiny:torchvision", image_size=64, device="cpu", input_features=inp, output_features=out,
        use_eef_state=True, use_lidar=True, **kw,
    )  # fmt: skip


def test_absent_tokens_dropout_and_required_modalities():
    cfg = _modality_cfg(eef_dropout=0.5, lidar_dropout=0.5)
    tok = ModalityTokens(cfg, 16)
    batch = {"observation.eef_state": torch.randn(64, 14), "observation.lidar": _cloud(64)}
    tok.eval()
    full = tok(batch, 64, "cpu")
    none = tok({}, 64, "cpu")
    assert full.shape == none.shape == (64, 2, 16)  # fusion width never depends on what arrived
    torch.testing.assert_close(none[:, 0], tok.absent["eef_state"][None].expand(64, -1))
    tok.train()
    dropped = tok(batch, 64, "cpu")
    absent = (dropped[:, 0] == tok.absent["eef_state"]).all(-1)
    assert 10 < int(absent.sum()) < 54  # about half the samples dropped to the absent token
    with pytest.raises(KeyError, match="observation.lidar.*requires"):
        ModalityTokens(_modality_cfg(required_modalities=["lidar"]), 16)({}, 2, "cpu")
    with pytest.raises(ValueError, match="expected 14"):
        tok.eval()({"observation.eef_state": torch.randn(2, 7)}, 2, "cpu")
    with pytest.raises(ValueError, match="use_lidar=False"):
        NeonConfig(backbone="tiny:torchvision", required_modalities=["lidar"])
    with pytest.raises(ValueError, match="not one of"):
        NeonConfig(backbone="tiny:torchvision", use_lidar=True, required_modalities=["sonar"])


def test_policy_with_all_modalities_runs_with_any_subset_missing():
    policy = NeonPolicy(_modality_cfg()).eval()
    batch = live_batch()
    extras = {"observation.eef_state": torch.randn(2, 14), "observation.lidar": _cloud()}
    outs = {}
    for subset in ([], ["observation.eef_state"], ["observation.lidar"], list(extras)):
        policy.reset()
        b = {**batch, **{k: extras[k] for k in subset}}
        outs[tuple(subset)] = policy.predict_action_chunk(b)
        assert outs[tuple(subset)].shape == (2, 16, 17)
    assert not torch.allclose(outs[()], outs[tuple(extras)])  # the modalities are used


def test_sim_lidar_sees_the_scene_not_the_robot():
    env = NeonG1Env(task="push", image_size=32, lidar=True, eef_state=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    pts = obs["robot_state"]["lidar"]
    valid = (pts != 0).any(-1)
    assert valid.sum() > 20
    assert np.all(pts[valid, 3] > 0) and np.all(np.linalg.norm(pts[valid, :3], axis=-1) < 5.5)
    # floor hits lie at the floor's height below the pelvis (about -0.79 m)
    assert np.any(np.abs(pts[valid, 2] + 0.793) < 0.01)
    assert obs["robot_state"]["eef_state"].shape == (14,)


@pytest.mark.slow
def test_sim_records_trains_and_evaluates_with_eef_and_lidar(tmp_path):
    """lerobot-train on a sim dataset with EEF + LiDAR (both required, so a missing one would fail),
    then lerobot-eval in the sim with both sensors routed through the env processor."""
    import json

    from helpers import run_cli, tiny_train_args

    from lerobot_policy_neon.sim.record import record_expert

    data = tmp_path / "data"
    record_expert(
        data, "reach", 3, image_size=64, eef_state=True, lidar=True, progress=False, repo_id="neon/omni"
    )
    run_cli(
        "lerobot-train",
        tiny_train_args(
            data, "neon/omni", tmp_path / "train",
            "--policy.use_eef_state=true", "--policy.use_lidar=true",
            "--policy.required_modalities=[eef_state,lidar]",
        ),
    )  # fmt: skip
    ckpt = tmp_path / "train/checkpoints/last/pretrained_model"
    saved = json.loads((ckpt / "config.json").read_text())
    assert saved["required_modalities"] == ["eef_state", "lidar"]
    args = [
        f"--policy.path={ckpt}", "--env.type=neon_g1", "--env.task=reach", "--env.image_size=64",
        "--env.eef_state=true", "--env.lidar=true", "--eval.n_episodes=1", "--eval.batch_size=1",
        "--policy.device=cpu", f"--output_dir={tmp_path / 'eval'}",
    ]  # fmt: skip
    run_cli("lerobot-eval", args)
    assert json.loads((tmp_path / "eval/eval_info.json").read_text())["overall"]["n_episodes"] == 1
    with pytest.raises(AssertionError, match="requires"):  # without the LiDAR the required check fires
        run_cli(
            "lerobot-eval", [a for a in args if a != "--env.lidar=true"] + [f"--output_dir={tmp_path / 'e2'}"]
        )


@pytest.mark.slow
def test_modalities_benchmark_quick_runs_every_variant(tmp_path):
    """`benchmarks/modalities.py --quick`: four decoders from one cache, rolled out with their sensors."""
    import json
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "modalities.py"
    proc = run_process([sys.executable, str(script), "--quick", "--work", str(tmp_path)])
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    rows = report["per_variant"]
    assert list(rows) == ["camera_proprio", "eef", "lidar", "eef_lidar"]
    for r in rows.values():  # --quick rolls 2 held-out episodes per variant: k of 2 and its interval
        k = round(r["pc_success"] * 2 / 100)
        assert r["pc_success"] == 50.0 * k
        assert r["ci95"] == [round(100 * x, 1) for x in wilson(k, 2)]
    # each extra encoder adds trainable parameters, so the variants really differ
    assert rows["camera_proprio"]["trainable_params"] < rows["eef"]["trainable_params"]
    assert rows["eef"]["trainable_params"] < rows["eef_lidar"]["trainable_params"]

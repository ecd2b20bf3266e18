"""`neon soup build`: our sim's G1 data + the real GR-1 sample (after `neon groot import`) -> one
G1-layout LeRobot v3 dataset with a per-column validity mask, resampled to one fps, that the
unchanged lerobot-train consumes."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
import yaml
from helpers import run_cli, tiny_train_args

from lerobot_policy_neon.data.layout import DatasetLayout
from lerobot_policy_neon.g1.embodiment import STAND_POSE, action_names
from lerobot_policy_neon.model.losses import chunk_mse
from lerobot_policy_neon.soup.build import build_soup, resample_indices
from lerobot_policy_neon.soup.recipe import RecipeError, parse_recipe

G1 = list(action_names("arms_only"))
GR1_MAP = {"kLeftShoulderPitch.q": "left_arm.0", "kLeftElbow.q": {"from": "left_arm.3", "scale": -1.0}}


@pytest.fixture(scope="module")
def gr1_v3(gr1_groot, tmp_path_factory):
    from lerobot_policy_neon.groot.importer import import_groot

    out = tmp_path_factory.mktemp("soup") / "gr1_v3"
    import_groot(gr1_groot, out, progress=False)
    return out


def _recipe(sim, gr1, **extra) -> dict:
    return {
        "name": "t",
        "repo_id": "neon/soup_t",
        "fps": 10,
        "image_size": 64,
        "sources": [
            {"name": "sim", "root": str(sim), "camera": "observation.images.ego_view"},
            {"name": "gr1", "root": str(gr1), "camera": "observation.images.ego_view", "weight": 0.4, "map": dict(GR1_MAP)},
        ],
        **extra,
    }  # fmt: skip


def _rows(root) -> pd.DataFrame:
    layout = DatasetLayout(root)
    return pd.concat([layout.episode_rows(ep) for ep in layout.episode_indices()], ignore_index=True)


def test_resampling_takes_the_nearest_frame_and_the_action_ending_the_output_step():
    obs, act = resample_indices(7, 20.0, 10.0)
    assert obs.tolist() == [0, 2, 4, 6] and act.tolist() == [1, 3, 5, 6]
    obs, act = resample_indices(5, 10.0, 10.0)
    assert obs.tolist() == act.tolist() == [0, 1, 2, 3, 4]


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda r: r.update(colour="red"), "unknown keys \\['colour'\\]"),
        (lambda r: r["sources"][1].update(weight=0), "sources\\[1\\].weight"),
        (lambda r: r["sources"][1]["map"].update({"kLeftKnee.q": "left_leg.3"}), "'kLeftKnee.q' is not a G1 column"),
        (lambda r: r["sources"][1].update(map={"kLeftElbow.q": {"scale": 2}}), "map.kLeftElbow.q"),
        (lambda r: r["sources"].append(dict(r["sources"][0])), "'sim' is used twice"),
        (lambda r: r.update(control_mode="legs_only"), "recipe.control_mode"),
    ],
)  # fmt: skip
def test_recipe_errors_name_the_field(change, message, tmp_path):
    recipe = _recipe(tmp_path / "a", tmp_path / "b")
    change(recipe)
    with pytest.raises(RecipeError, match=message):
        parse_recipe(recipe)


def test_sources_are_checked_before_anything_is_written(sim_reach_small, gr1_v3, gr1_groot, tmp_path):
    no_map = _recipe(sim_reach_small, gr1_v3)
    del no_map["sources"][1]["map"]
    with pytest.raises(RecipeError, match="give a `map`"):  # GR-1 columns are never pasted by position
        build_soup(parse_recipe(no_map), tmp_path / "a", progress=False)
    bad_col = _recipe(sim_reach_small, gr1_v3)
    bad_col["sources"][1]["map"] = {"kLeftElbow.q": "left_arm.9"}
    with pytest.raises(RecipeError, match="'left_arm.9', which is not a column"):
        build_soup(parse_recipe(bad_col), tmp_path / "b", progress=False)
    raw_v2 = _recipe(sim_reach_small, gr1_groot)
    with pytest.raises(RecipeError, match="neon groot import"):
        build_soup(parse_recipe(raw_v2), tmp_path / "c", progress=False)
    cam = _recipe(sim_reach_small, gr1_v3)
    cam["sources"][0]["camera"] = "observation.images.wrist"
    with pytest.raises(RecipeError, match="no camera 'observation.images.wrist'"):
        build_soup(parse_recipe(cam), tmp_path / "d", progress=False)
    assert not any(tmp_path.iterdir())


@pytest.fixture(scope="module")
def soup(sim_reach_small, gr1_v3, tmp_path_factory):
    recipe = tmp_path_factory.mktemp("recipe") / "soup.yaml"
    recipe.write_text(yaml.safe_dump(_recipe(sim_reach_small, gr1_v3)))
    out = recipe.parent / "soup"
    run_cli("neon", ["soup", "build", str(recipe), "--out", str(out)])
    return out


def test_soup_maps_by_name_masks_the_rest_and_resamples(soup, sim_reach_small, gr1_v3):
    report = json.loads((soup / "meta" / "soup_report.json").read_text())
    sim_r, gr1_r = report["sources"]["sim"], report["sources"]["gr1"]
    assert sim_r["episodes_written"] == 3 and gr1_r["episodes_written"] == 2  # round(0.4 x 5)
    assert gr1_r["fps"] == "20 -> 10" and gr1_r["valid_columns"] == ["kLeftShoulderPitch.q", "kLeftElbow.q"]
    info = json.loads((soup / "meta" / "info.json").read_text())
    assert info["fps"] == 10 and info["features"]["observation.images.ego_view"]["shape"] == [64, 64, 3]
    rows = _rows(soup)
    mask = np.stack(rows["action_mask"].to_numpy())
    action = np.stack(rows["action"].to_numpy())
    sim_rows = rows["episode_index"] < 3
    assert mask[sim_rows].min() == 1.0  # our sim carries the G1 layout: every column valid
    np.testing.assert_array_equal(action[sim_rows], np.stack(_rows(sim_reach_small)["action"].to_numpy()))
    gr = ~sim_rows.to_numpy()
    valid = [G1.index("kLeftShoulderPitch.q"), G1.index("kLeftElbow.q")]
    assert mask[gr][:, valid].min() == 1.0 and mask[gr].sum(1).max() == 2.0
    invalid = [i for i in range(len(G1)) if i not in valid]
    stand = np.array([STAND_POSE.get(n, 0.0) for n in G1], dtype=np.float32)
    np.testing.assert_array_equal(
        action[gr][:, invalid], np.broadcast_to(stand[invalid], (gr.sum(), len(invalid)))
    )
    # the first GR-1 episode written: frames at 10 fps = every other source frame, mapped by name
    src = DatasetLayout(gr1_v3)
    cols = src.features["action"]["names"]
    first_ep = int(rows["episode_index"][gr].iloc[0])
    out_ep = rows[rows["episode_index"] == first_ep]
    src_ep = src.episode_rows(gr1_r["source_episodes"][0])
    n_src = len(src_ep)
    assert len(out_ep) == len(resample_indices(n_src, 20.0, 10.0)[0]) == (n_src + 1) // 2
    src_act = np.stack(src_ep["action"].to_numpy())
    _, act_idx = resample_indices(n_src, 20.0, 10.0)
    got = np.stack(out_ep["action"].to_numpy())
    np.testing.assert_allclose(got[:, valid[0]], src_act[act_idx, cols.index("left_arm.0")], rtol=1e-6)
    np.testing.assert_allclose(got[:, valid[1]], -src_act[act_idx, cols.index("left_arm.3")], rtol=1e-6)


def test_soup_stats_are_over_valid_values_only(soup):
    rows = _rows(soup)
    mask = np.stack(rows["action_mask"].to_numpy()) > 0.5
    action = np.stack(rows["action"].to_numpy()).astype(np.float64)
    stats = json.loads((soup / "meta" / "stats.json").read_text())["action"]
    wrist = G1.index("kLeftWristPitch.q")  # valid in the sim episodes only
    assert not mask[:, wrist].all()
    valid = action[mask[:, wrist], wrist]
    assert stats["mean"][wrist] == pytest.approx(valid.mean(), abs=1e-6)
    assert stats["q01"][wrist] == pytest.approx(np.quantile(valid, 0.01), abs=1e-6)
    assert stats["mean"][wrist] != pytest.approx(action[:, wrist].mean(), abs=1e-3)  # what it was


def test_masked_columns_do_not_enter_the_loss():
    sq = torch.rand(2, 4, 3)
    mask = torch.tensor([[1.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    changed = sq.clone()
    changed[0, :, 1] += 100.0  # an invalid column of sample 0
    np.testing.assert_allclose(chunk_mse(sq, None, mask)[0], chunk_mse(changed, None, mask)[0])
    assert chunk_mse(changed, None, mask)[1] == chunk_mse(changed, None, None)[1]
    assert chunk_mse(changed, None, None)[0] > chunk_mse(sq, None, None)[0] + 10


@pytest.mark.slow
def test_soup_trains_through_lerobot_train(soup, tmp_path):
    run_cli("lerobot-train", tiny_train_args(soup, "neon/soup_t", tmp_path / "train", steps=3))
    assert (tmp_path / "train/checkpoints/last/pretrained_model/model.safetensors").is_file()


def test_policy_loss_ignores_the_columns_a_source_lacks():
    from helpers import live_batch, tiny_config

    from lerobot_policy_neon.modeling_neon import NeonPolicy

    torch.manual_seed(0)
    policy = NeonPolicy(tiny_config()).eval()
    batch = live_batch(2)
    batch["action"] = torch.randn(2, 16, 17)
    batch["action_mask"] = torch.ones(2, 17)
    batch["action_mask"][:, 4:] = 0.0  # e.g. a GR-1 source: only 4 G1 columns have a counterpart
    other = {**batch, "action": batch["action"].clone()}
    other["action"][:, :, 4:] += 50.0
    assert policy.forward(batch)[0] == policy.forward(other)[0]
    unmasked = {k: v for k, v in other.items() if k != "action_mask"}
    assert policy.forward(unmasked)[0] > policy.forward(batch)[0] + 100

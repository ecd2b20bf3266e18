"""GR00T interchange on real data: the GR00T-Dreams GR-1 sample and our own sim recordings."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from helpers import run_cli

from lerobot_policy_neon.data.checks import check_dataset
from lerobot_policy_neon.data.layout import DatasetLayout, decode_span
from lerobot_policy_neon.groot.export import export_groot
from lerobot_policy_neon.groot.importer import import_groot


def _columns(root) -> dict[str, np.ndarray]:
    ds = DatasetLayout(root)
    rows = pd.concat([ds.episode_rows(ep) for ep in ds.episode_indices()], ignore_index=True)
    return {
        c: np.stack(rows[c].to_numpy()) if rows[c].dtype == object else rows[c].to_numpy()
        for c in rows.columns
    }


@pytest.fixture(scope="module")
def gr1_v3(gr1_groot, tmp_path_factory):
    out = tmp_path_factory.mktemp("groot") / "gr1_v3"
    report = import_groot(gr1_groot, out, progress=False)
    return out, report


def test_import_real_groot_dataset(gr1_groot, gr1_v3):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out, report = gr1_v3
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    # modality names become the per-dimension feature names
    names = info["features"]["observation.state"]["names"]
    assert names[:2] == ["left_arm.0", "left_arm.1"] and names[41:] == ["waist.0", "waist.1", "waist.2"]
    # the listed-but-absent 800x1280 camera is dropped and reported; the late timestamps re-based
    assert report["dropped_video_features"] == ["observation.images.egoview"]
    assert (
        len(report["timestamps_rebased"]) == 5 and report["timestamps_rebased"][0]["first_timestamp_s"] > 0.04
    )
    assert (out / "meta" / "modality.json").is_file()

    ds = LeRobotDataset("gr1", root=out, video_backend="pyav")
    assert (ds.num_episodes, ds.num_frames) == (5, 2096)
    src = pd.read_parquet(gr1_groot / "data/chunk-000/episode_000001.parquet")
    item = ds[416 + 100]  # episode 1, frame 100
    assert int(item["episode_index"]) == 1
    for key in ("observation.state", "action"):  # the loader hands float64 columns out as float32
        want = np.asarray(src[key][100], dtype=np.float32)
        np.testing.assert_array_equal(item[key].numpy().astype(np.float32), want)
    assert item["task"] == "pick the sweet potato from the counter and place it in the plate"
    # videos were stream-copied: frame 100 decodes to the source's frame 100 exactly
    src_frames = list(decode_span(DatasetLayout(gr1_groot).video(1, "observation.images.ego_view"), 20.0))
    got = (item["observation.images.ego_view"].permute(1, 2, 0).numpy() * 255).round()
    np.testing.assert_allclose(got, src_frames[100], atol=1)
    assert check_dataset(out, progress=False)["errors"] == 0


def test_groot_round_trip_real_dataset(gr1_v3, tmp_path):
    """v3 -> GR00T v2.1 -> v3 keeps every tabular value and the frames (re-encoded, close)."""
    out, _ = gr1_v3
    v2 = tmp_path / "gr1_v2"
    export_groot(out, v2, progress=False)
    report = check_dataset(v2, progress=False)
    assert report["layout"] == "v2" and report["errors"] == 0 and report["warnings"] == 0
    back = tmp_path / "gr1_v3_again"
    import_groot(v2, back, progress=False)
    a, b = _columns(out), _columns(back)
    assert sorted(a) == sorted(b)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    src = list(decode_span(DatasetLayout(out).video(4, "observation.images.ego_view"), 20.0))
    again = list(decode_span(DatasetLayout(back).video(4, "observation.images.ego_view"), 20.0))
    assert len(src) == len(again) == 328
    assert np.abs(np.stack(src).astype(float) - np.stack(again)).mean() < 3.0  # h264 crf 18


def test_export_sim_dataset_modality_from_embodiment(sim_reach_small, tmp_path):
    out = tmp_path / "g1_v2"
    run_cli("neon", ["groot", "export", str(sim_reach_small), str(out)])
    modality = json.loads((out / "meta" / "modality.json").read_text())
    assert modality["action"] == {
        "left_arm": {"start": 0, "end": 7, "absolute": True},
        "right_arm": {"start": 7, "end": 14, "absolute": True},
        "navigate_command": {"start": 14, "end": 17, "absolute": True},
    }
    assert modality["video"] == {"ego_view": {"original_key": "observation.images.ego_view"}}
    stats = json.loads((out / "meta" / "stats.json").read_text())
    assert {"mean", "std", "min", "max", "q01", "q99"} <= set(stats["action"])
    episodes = [json.loads(x) for x in (out / "meta" / "episodes.jsonl").read_text().splitlines()]
    assert [e["episode_index"] for e in episodes] == [0, 1, 2]
    assert (out / "data/chunk-000/episode_000002.parquet").is_file()
    assert (out / "videos/chunk-000/observation.images.ego_view/episode_000002.mp4").is_file()
    assert check_dataset(out, progress=False)["errors"] == 0
    back = tmp_path / "g1_v3"
    import_groot(out, back, progress=False)
    a, b = _columns(sim_reach_small), _columns(back)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    names = json.loads((back / "meta" / "info.json").read_text())["features"]["action"]["names"]
    assert names[:1] + names[14:] == [
        "left_arm.0",
        "navigate_command.0",
        "navigate_command.1",
        "navigate_command.2",
    ]


def test_refuses_wrong_layout_and_existing_output(gr1_groot, sim_reach_small, tmp_path):
    with pytest.raises(ValueError, match="v2 dataset"):
        export_groot(gr1_groot, tmp_path / "x")
    with pytest.raises(ValueError, match="v3 dataset"):
        import_groot(sim_reach_small, tmp_path / "y")
    (tmp_path / "exists").mkdir()
    with pytest.raises(FileExistsError, match="exists"):
        import_groot(gr1_groot, tmp_path / "exists")

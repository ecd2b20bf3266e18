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
    assert info["splits"] == {"train": "0:5"}  # the episodes present, not the source's "0:100"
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


def _stub_gr00t(registered: dict):
    """Stand-ins for the GR00T API names the modality config file imports (GR00T is not installed
    here): they record what the file registers, nothing more."""
    import sys
    import types

    def module(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        sys.modules[name] = m

    class Enumish:
        def __getattr__(self, name):
            return name

    def config(**kw):
        return kw

    module("gr00t")
    module("gr00t.configs")
    module("gr00t.configs.data")
    module(
        "gr00t.configs.data.embodiment_configs",
        register_modality_config=lambda cfg, embodiment_tag: registered.update(cfg=cfg, tag=embodiment_tag),
    )
    module("gr00t.data")
    module("gr00t.data.embodiment_tags", EmbodimentTag=Enumish())
    module(
        "gr00t.data.types",
        ActionConfig=config,
        ModalityConfig=config,
        ActionFormat=Enumish(),
        ActionRepresentation=Enumish(),
        ActionType=Enumish(),
    )


def test_export_is_what_both_groot_loader_generations_read(gr1_v3, tmp_path):
    """The N1.5 failures (video info under the wrong name, v3 stats with `count`, quantiles that are
    an aggregate of per-episode ones, an AV1 codec claimed for h264 files) are gone, and
    `neon data check` says so; the same checks flag each failure on a broken copy."""
    import shutil

    import av

    out, _ = gr1_v3
    v2 = tmp_path / "gr1_v2"
    export_groot(out, v2, progress=False)
    info = json.loads((v2 / "meta" / "info.json").read_text())
    cam = info["features"]["observation.images.ego_view"]
    assert cam["names"][-1] == "channels" and "video_info" not in cam and cam["fps"] == 20.0
    path = v2 / "videos/chunk-000/observation.images.ego_view/episode_000000.mp4"
    with av.open(str(path)) as c:
        assert cam["info"]["video.codec"] == c.streams.video[0].codec_context.name == "h264"
    stats = json.loads((v2 / "meta" / "stats.json").read_text())
    rows = pd.concat([pd.read_parquet(p) for p in sorted((v2 / "data").rglob("*.parquet"))])
    action = np.stack(rows["action"].to_numpy())
    for key, width in (("observation.state", 44), ("action", 44)):
        assert sorted(stats[key]) == ["max", "mean", "min", "q01", "q99", "std"]
        assert all(len(v) == width for v in stats[key].values())
    np.testing.assert_allclose(stats["action"]["q01"], np.quantile(action, 0.01, axis=0), atol=1e-9)
    assert "annotation.human.action.task_description" in stats  # every column the data has
    assert check_dataset(v2, progress=False)["findings"] == []

    def flagged(name, edit_info=None, edit_stats=None) -> set:
        broken = tmp_path / name
        shutil.copytree(v2, broken)
        i, st = json.loads(json.dumps(info)), json.loads(json.dumps(stats))
        (edit_info or (lambda _: None))(i["features"]["observation.images.ego_view"])
        (edit_stats or (lambda _: None))(st)
        (broken / "meta" / "info.json").write_text(json.dumps(i))
        (broken / "meta" / "stats.json").write_text(json.dumps(st))
        return {(f["check"], f["key"]) for f in check_dataset(broken, progress=False)["findings"]}

    def renamed(feat):  # what the old export did: `info` -> `video_info` beside "channels" names
        feat["video_info"] = feat.pop("info")

    def v3_stats(st):  # LeRobot v3's aggregate, as the old export copied it
        st["action"]["count"] = [len(action)]
        st["action"]["q01"] = (np.asarray(st["action"]["q01"]) + 0.3 * np.ptp(action, axis=0)).tolist()

    assert ("video_info", "observation.images.ego_view") in flagged("renamed", edit_info=renamed)
    av1 = flagged("av1", edit_info=lambda f: f["info"].update({"video.codec": "av1"}))
    assert ("video_codec", "observation.images.ego_view.info.video.codec") in av1
    assert {("stats_shape", "action.count"), ("quantiles", "action.q01")} <= flagged(
        "v3", edit_stats=v3_stats
    )


def test_export_unitree_g1_layout_and_modality_config_file(tmp_path):
    from lerobot_policy_neon.g1.embodiment import JOINTS
    from lerobot_policy_neon.groot.embodiments import FILLED
    from lerobot_policy_neon.sim.record import record_expert

    whole = tmp_path / "whole"
    record_expert(whole, "reach", 2, control_mode="whole_body", image_size=64, seed=0, progress=False)
    g1 = tmp_path / "g1"
    run_cli("neon", ["groot", "export", str(whole), str(g1), "--embodiment", "unitree_g1"])
    modality = json.loads((g1 / "meta" / "modality.json").read_text())
    assert list(modality["state"]) == [
        "left_leg", "right_leg", "waist", "left_arm", "right_arm", "left_hand", "right_hand"
    ]  # fmt: skip
    assert list(modality["action"])[-2:] == ["base_height_command", "navigate_command"]
    assert modality["annotation"] == {"human.task_description": {}}
    note = json.loads((g1 / "meta" / "neon_export.json").read_text())
    assert set(note["filled"]) == set(FILLED) and note["action_horizon"] == 50
    rows = pd.read_parquet(g1 / "data/chunk-000/episode_000000.parquet")
    src = DatasetLayout(whole).episode_rows(0)
    names = json.loads((whole / "meta" / "info.json").read_text())["features"]["observation.state"]["names"]
    state, src_state = np.stack(rows["observation.state"]), np.stack(src["observation.state"])
    elbow = modality["state"]["left_arm"]["start"] + [j.key for j in JOINTS if j.group == "left_arm"].index(
        "kLeftElbow.q"
    )
    np.testing.assert_allclose(state[:, elbow], src_state[:, names.index("kLeftElbow.q")], atol=1e-6)
    hand = modality["state"]["left_hand"]
    assert not state[:, hand["start"] : hand["end"]].any()  # filled: zeros
    assert "annotation.human.task_description" in rows.columns
    assert check_dataset(g1, progress=False)["errors"] == 0
    arms = tmp_path / "arms"
    record_expert(arms, "reach", 1, image_size=64, seed=0, progress=False)
    with pytest.raises(ValueError, match="whole_body"):  # arms_only has no legs or waist
        export_groot(arms, tmp_path / "x", embodiment="unitree_g1", progress=False)

    nb = tmp_path / "nb"
    export_groot(whole, nb, progress=False, action_horizon=400)  # new_embodiment: Neon's groups
    note = json.loads((nb / "meta" / "neon_export.json").read_text())
    assert [e["episode_index"] for e in note["episodes_shorter_than_horizon"]] == [0, 1]
    registered: dict = {}
    _stub_gr00t(registered)
    source = (nb / "meta" / "gr00t_modality_config.py").read_text()
    exec(compile(source, "gr00t_modality_config.py", "exec"), {})
    modality = json.loads((nb / "meta" / "modality.json").read_text())
    cfg = registered["cfg"]
    assert registered["tag"] == "NEW_EMBODIMENT"
    assert cfg["state"]["modality_keys"] == list(modality["state"])
    assert cfg["action"]["modality_keys"] == list(modality["action"])
    assert len(cfg["action"]["action_configs"]) == len(modality["action"])
    assert cfg["action"]["delta_indices"] == list(range(400))
    assert cfg["language"]["modality_keys"] == ["annotation.human.action.task_description"]

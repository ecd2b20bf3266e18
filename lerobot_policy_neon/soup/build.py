"""`neon soup build recipe.yaml --out D`: several LeRobot datasets -> one LeRobot v3 dataset in the G1 layout.

Streams one source episode at a time (its rows and decoded frames only), resamples it to the recipe's
fps (observation k = the source frame nearest k/fps; its action = the source action at the end of
that output step), maps state and action columns by name onto the G1 layout with a per-frame
`action_mask` (1 = valid, 0 = no counterpart in that source), renames and resizes the camera, and
writes with LeRobot's own `LeRobotDataset` writer. The state and action statistics in
`meta/stats.json` (what training normalises with) are then recomputed over the valid values only:
the stand-pose values written into masked columns would otherwise pull every mean and quantile
toward them. The result is written to `<out>.partial` and renamed when complete; sources are only read.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
from PIL import Image

from ..data.layout import DatasetLayout, column_values, decode_span
from ..g1.embodiment import CONTROL_MODES, STAND_POSE
from ..sim.dataset_features import dataset_features
from .recipe import Recipe, RecipeError, Source

MASK_KEY = "action_mask"


def _masked_stats(root: Path) -> None:
    """Rewrite meta/stats.json's state and action entries over frames whose mask marks them valid
    (per column; a column valid nowhere keeps LeRobot's figures)."""
    layout = DatasetLayout(root)
    rows = [layout.episode_rows(ep) for ep in layout.episode_indices()]
    mask = np.concatenate([column_values(r, MASK_KEY) for r in rows]) > 0.5
    path = root / "meta" / "stats.json"
    stats = json.loads(path.read_text())
    for key in ("observation.state", "action"):
        values = np.concatenate([column_values(r, key) for r in rows])
        entry = stats[key]
        for d in range(values.shape[1]):
            valid = values[mask[:, d], d]
            if not len(valid):
                continue
            figures = {"min": valid.min(), "max": valid.max(), "mean": valid.mean(), "std": valid.std()}
            figures |= {q: np.quantile(valid, int(q[1:]) / 100) for q in entry if q.startswith("q")}
            for stat, value in figures.items():
                if stat in entry:
                    entry[stat][d] = float(value)
    path.write_text(json.dumps(stats, indent=4))


def _column_plan(src: Source, layout: DatasetLayout, targets: tuple[str, ...]) -> list[tuple | None]:
    """Per G1 column: (source index, scale, offset) or None (no counterpart: invalid)."""
    where = f"source {src.name!r} ({src.root})"
    names = {}
    for key in ("action", "observation.state"):
        feat = layout.features.get(key)
        if feat is None or not feat.get("names"):
            raise RecipeError(f"{where}: {key!r} has no per-column names in info.json")
        names[key] = list(feat["names"])
    if names["action"] != names["observation.state"]:
        raise RecipeError(f"{where}: state and action columns differ; the soup maps both with one map")
    cols = names["action"]
    if src.columns is None:
        missing = [t for t in targets if t not in cols]
        if missing:
            raise RecipeError(
                f"{where}: has no columns {missing} of the G1 layout; give a `map` naming the source "
                f"column for each G1 column it has (source columns: {cols})"
            )
        return [(cols.index(t), 1.0, 0.0) for t in targets]
    plan = []
    for t in targets:
        m = src.columns.get(t)
        if m is None:
            plan.append(None)
            continue
        if m.source not in cols:
            raise RecipeError(f"{where}: map.{t} names {m.source!r}, which is not a column; columns: {cols}")
        plan.append((cols.index(m.source), m.scale, m.offset))
    return plan


def _apply(plan: list[tuple | None], row: np.ndarray, defaults: np.ndarray) -> np.ndarray:
    out = defaults.copy()
    for i, p in enumerate(plan):
        if p is not None:
            out[i] = row[p[0]] * p[1] + p[2]
    return out


def _draw(episodes: list[int], weight: float, rng: np.random.Generator) -> list[int]:
    """round(weight x n) episodes: whole passes over the source, then a random subset without repeats."""
    n = max(1, round(weight * len(episodes)))
    passes, rest = divmod(n, len(episodes))
    picked = list(episodes) * passes + sorted(rng.choice(episodes, rest, replace=False).tolist())
    return picked


def resample_indices(n: int, fps_in: float, fps_out: float) -> tuple[np.ndarray, np.ndarray]:
    """(observation, action) source indices of each output frame of an n-frame episode."""
    r = fps_in / fps_out
    count = int(np.floor((n - 1) / r)) + 1
    k = np.arange(count)
    obs = np.minimum(np.rint(k * r).astype(int), n - 1)
    act = np.clip(np.rint((k + 1) * r).astype(int) - 1, obs, n - 1)
    return obs, act


def build_soup(recipe: Recipe, out: str | Path, progress: bool = True) -> dict:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from tqdm import tqdm

    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists: choose another --out or remove it")
    partial = out.with_name(out.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)  # an interrupted build left it; sources are untouched
    targets = CONTROL_MODES[recipe.control_mode]
    defaults = np.array([STAND_POSE.get(t, 0.0) for t in targets], dtype=np.float32)
    features = dataset_features(recipe.control_mode, recipe.image_size, cameras=(recipe.camera,))
    features[MASK_KEY] = {"dtype": "float32", "shape": (len(targets),), "names": list(targets)}
    layouts = {}
    for src in recipe.sources:  # validate every source before writing anything
        layout = DatasetLayout(src.root)
        if layout.version != "v3":
            raise RecipeError(f"source {src.name!r}: {src.root} is LeRobot v2; run `neon groot import` first")
        if src.camera not in layout.video_keys:
            raise RecipeError(f"source {src.name!r}: no camera {src.camera!r}; cameras: {layout.video_keys}")
        layouts[src.name] = (layout, _column_plan(src, layout, targets))
    ds = LeRobotDataset.create(
        repo_id=recipe.repo_id, fps=recipe.fps, root=partial, robot_type="unitree_g1", features=features
    )
    rng = np.random.default_rng(recipe.seed)
    report = {"recipe": recipe.name, "fps": recipe.fps, "columns": list(targets), "sources": {}}
    size = (recipe.image_size, recipe.image_size)
    for src in recipe.sources:
        layout, plan = layouts[src.name]
        mask = np.array([p is not None for p in plan], dtype=np.float32)
        drawn = _draw(layout.episode_indices(), src.weight, rng)
        frames_out = 0
        bar = tqdm(drawn, desc=f"soup {src.name}", disable=not progress)
        for ep in bar:
            rows = layout.episode_rows(ep)
            images = list(decode_span(layout.video(ep, src.camera), layout.fps))
            n = min(len(rows), len(images))
            states = np.stack(rows["observation.state"].to_numpy()[:n]).astype(np.float32)
            actions = np.stack(rows["action"].to_numpy()[:n]).astype(np.float32)
            tasks = rows["task_index"].to_numpy()[:n]
            for oi, ai in zip(*resample_indices(n, layout.fps, recipe.fps), strict=True):
                image = Image.fromarray(images[oi]).resize(size, Image.BILINEAR)
                ds.add_frame(
                    {
                        f"observation.images.{recipe.camera}": np.asarray(image),
                        "observation.state": _apply(plan, states[oi], defaults),
                        "action": _apply(plan, actions[ai], defaults),
                        MASK_KEY: mask,
                        "task": layout.tasks[int(tasks[oi])],
                    }
                )
                frames_out += 1
            ds.save_episode()
        report["sources"][src.name] = {
            "root": str(src.root),
            "camera": f"{src.camera} -> observation.images.{recipe.camera}",
            "fps": f"{layout.fps:g} -> {recipe.fps}",
            "weight": src.weight,
            "episodes_in_source": len(layout.episode_indices()),
            "episodes_written": len(drawn),
            "source_episodes": drawn,  # in output order
            "frames_written": frames_out,
            "valid_columns": [t for t, p in zip(targets, plan, strict=True) if p is not None],
            "invalid_columns": [t for t, p in zip(targets, plan, strict=True) if p is None],
        }
    ds.finalize()
    _masked_stats(partial)
    total = sum(s["frames_written"] for s in report["sources"].values())
    for s in report["sources"].values():
        s["frame_share"] = round(s["frames_written"] / total, 4)
    (partial / "meta" / "soup_report.json").write_text(json.dumps(report, indent=2))
    partial.rename(out)
    return report

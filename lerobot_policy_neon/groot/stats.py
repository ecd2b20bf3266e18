"""Statistics in the shape GR00T's loaders read (LeRobot v2.1 `meta/stats.json`, one
`episodes_stats.jsonl` line per episode), computed over the frames themselves.

Every numeric column the data has (state, action, timestamps, indices, annotations) gets mean, std,
min, max, q01 and q99, each a list of the column's width: GR00T N1.5 slices every stat of a state
or action key by its modality range, so a stat of another length (LeRobot v3's `count`) breaks it,
and N1.5 normalises with q01/q99, which must be quantiles over all frames, not LeRobot's aggregate
of per-episode quantiles. Video columns have no stats here.
"""

from __future__ import annotations

import numpy as np

from ..data.layout import column_values

STATS = ("mean", "std", "min", "max", "q01", "q99")


def numeric_columns(features: dict) -> list[str]:
    return [k for k, f in features.items() if f.get("dtype") not in ("video", "image", "string")]


def column_stats(values: np.ndarray) -> dict[str, list[float]]:
    q01, q99 = np.quantile(values, [0.01, 0.99], axis=0)
    return {
        "mean": values.mean(axis=0).tolist(),
        "std": values.std(axis=0).tolist(),
        "min": values.min(axis=0).tolist(),
        "max": values.max(axis=0).tolist(),
        "q01": q01.tolist(),
        "q99": q99.tolist(),
    }


class DatasetStats:
    """Collects each episode's columns; `episode` gives that episode's stats (with v2.1's `count`),
    `dataset` the stats over every frame of every episode added."""

    def __init__(self, columns: list[str]):
        self.columns = columns
        self._values: dict[str, list[np.ndarray]] = {k: [] for k in columns}

    def episode(self, rows) -> dict:
        out = {}
        for key in self.columns:
            if key not in rows.columns or not len(rows):
                continue
            values = column_values(rows, key)
            self._values[key].append(values)
            out[key] = {**column_stats(values), "count": [len(values)]}
        return out

    def dataset(self) -> dict:
        return {k: column_stats(np.concatenate(v)) for k, v in self._values.items() if v}

"""What GR00T's own loaders need of a v2 layout, checked by `neon data check` (written from GR00T's
documented format and the failures its N1.5 and N1.7 loaders showed; no GR00T code):

- each video feature's info dict where its `names` make N1.5 look (`info` when the names say
  "channels", `video_info` when they say "channel"), with fps, codec and pixel format, and the
  codec, pixel format and fps the files really have;
- `meta/stats.json` present (N1.6+ require it), every stat of a state/action key a list of the
  column's width (N1.5 slices each by the modality's range: LeRobot v3's `count` breaks it);
- stored q01/q99 against a recomputation over all frames (N1.5 normalises with them; LeRobot's
  aggregate of per-episode quantiles can be far off).
"""

from __future__ import annotations

import json

import numpy as np

from .layout import column_values

STAT_KEYS = ("mean", "std", "min", "max", "q01", "q99")
INFO_KEYS = ("video.fps", "video.codec", "video.pix_fmt")
QUANTILE_TOL = 0.05  # of the dimension's range


class GrootLoaderChecks:
    def __init__(self, checker):
        self.c, self.ds = checker, checker.ds
        self.stats: dict | None = None
        self._values: dict[str, list[np.ndarray]] = {}
        cols = {"observation.state", "action"}  # the state/action columns modality.json slices
        for part, default in (("state", "observation.state"), ("action", "action")):
            for spec in (self.ds.modality or {}).get(part, {}).values():
                cols.add(spec.get("original_key", default))
        self.columns = sorted(c for c in cols if c in self.ds.features)

    def check_meta(self) -> None:
        self._check_video_info()
        self._check_stats_shapes()

    def _check_video_info(self) -> None:
        for key in self.ds.video_keys:
            self.c.checked["video_info"] += 1
            feat = self.ds.features[key]
            names = list(feat.get("names") or [])
            field = "info" if "channels" in names else "video_info" if "channel" in names else None
            if field is None:
                self.c.add("error", "video_info", None, key, f"names {names} name no 'channel(s)' axis")
                continue
            info = feat.get(field)
            if not isinstance(info, dict):
                self.c.add(
                    "error",
                    "video_info",
                    None,
                    key,
                    f"names say {names[-1]!r}, so GR00T N1.5 reads features[{key!r}][{field!r}]; it is missing",
                )
                continue
            missing = [k for k in INFO_KEYS if k not in info]
            if missing:
                self.c.add("error", "video_info", None, f"{key}.{field}", f"lacks {missing}")
                continue
            self._check_codec(key, info, field)

    def _check_codec(self, key: str, info: dict, field: str) -> None:
        import av

        first = next((ep for ep in self.ds.episode_indices() if self.ds.video(ep, key).path.is_file()), None)
        if first is None:
            return
        self.c.checked["video_codec"] += 1
        path = self.ds.video(first, key).path
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            real = {
                "video.codec": stream.codec_context.name,
                "video.pix_fmt": stream.codec_context.pix_fmt,
                "video.fps": float(stream.average_rate),
            }
        for k, value in real.items():
            said = info[k]
            same = abs(float(said) - value) < 0.01 if k == "video.fps" else str(said) == str(value)
            if not same:
                self.c.add(
                    "error",
                    "video_codec",
                    first,
                    f"{key}.{field}.{k}",
                    f"info.json says {said!r}, {path.name} is {value!r}",
                )

    def _check_stats_shapes(self) -> None:
        path = self.ds.root / "meta" / "stats.json"
        self.c.checked["stats_shape"] += 1
        if not path.is_file():
            self.c.add(
                "error", "stats_shape", None, "meta/stats.json", "missing; GR00T N1.6+ loaders need it"
            )
            return
        self.stats = json.loads(path.read_text())
        for col in self.columns:
            width = int(np.prod(self.ds.features[col]["shape"]))
            entry = self.stats.get(col)
            if not isinstance(entry, dict):
                self.c.add("error", "stats_shape", None, col, "no stats in meta/stats.json")
                continue
            missing = [k for k in STAT_KEYS if k not in entry]
            if missing:
                self.c.add("error", "stats_shape", None, col, f"stats lack {missing}")
            for stat, value in entry.items():
                length = len(np.asarray(value, dtype=object).reshape(-1))
                if length != width:
                    self.c.add(
                        "error",
                        "stats_shape",
                        None,
                        f"{col}.{stat}",
                        f"has {length} values for a width-{width} column: GR00T N1.5 slices every stat "
                        f"by the modality's index range",
                    )

    def add_episode(self, rows) -> None:
        for col in self.columns:
            if col not in rows.columns or not len(rows):
                continue
            values = column_values(rows, col)
            if values.shape[1] == int(np.prod(self.ds.features[col]["shape"])):  # else: a width error
                self._values.setdefault(col, []).append(values)

    def check_quantiles(self) -> None:
        if not self.stats:
            return
        for col, parts in self._values.items():
            entry = self.stats.get(col) or {}
            if not all(k in entry for k in ("q01", "q99")):
                continue
            self.c.checked["quantiles"] += 1
            values = np.concatenate(parts)
            true = np.quantile(values, [0.01, 0.99], axis=0)
            span = np.maximum(values.max(axis=0) - values.min(axis=0), 1e-6)
            for q, stored, real in (("q01", entry["q01"], true[0]), ("q99", entry["q99"], true[1])):
                stored = np.asarray(stored, dtype=np.float64).reshape(-1)
                if stored.shape != real.shape:
                    continue  # reported by the shape check
                off = np.abs(stored - real) / span
                if (off > QUANTILE_TOL).any():
                    d = int(np.argmax(off))
                    self.c.add(
                        "warning",
                        "quantiles",
                        None,
                        f"{col}.{q}",
                        f"dim {d}: stored {stored[d]:.4f}, {real[d]:.4f} over all {len(values)} frames "
                        f"({100 * off[d]:.0f}% of its range; {int((off > QUANTILE_TOL).sum())} dims off by "
                        f"> {100 * QUANTILE_TOL:.0f}%): GR00T N1.5 normalises with these",
                    )

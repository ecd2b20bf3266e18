"""`neon data check <dataset>`: the pre-training checklist as code, for LeRobot v3 and GR00T v2 layouts.

Each problem is a `Finding` naming the check, the episode, the key and what was expected. Errors make
the command exit non-zero; warnings are things a loader tolerates but a user should know about
(e.g. GR00T's sample data starts its timestamps one frame late).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass

import numpy as np
from tqdm import tqdm

from ..g1.embodiment import JOINT_BY_KEY
from ..g1.safety import SafetyConfig
from .layout import DatasetLayout, column_values, decode_span

TIME_TOL_S = 1e-3
MAX_LEAD = 8  # steps searched for the action -> state lead
# A joint whose state moves faster than this between frames jumped (e.g. a scene reset inside an
# episode): twice the speed Neon's safety layer lets a command move, capped by the URDF limit.
JUMP_SPEED_FACTOR = 2.0


@dataclass(frozen=True)
class Finding:
    severity: str  # "error" | "warning"
    check: str
    episode: int | None
    key: str | None
    message: str

    def __str__(self) -> str:
        where = ", ".join(
            p for p in (f"episode {self.episode}" if self.episode is not None else "", self.key or "") if p
        )
        return f"{self.severity.upper():7s} [{self.check}] {where}: {self.message}"


def _names(feature: dict) -> list[str] | None:
    names = feature.get("names")
    if isinstance(names, dict):
        names = next(iter(names.values()), None)
    return list(names) if names else None


class DatasetChecker:
    def __init__(
        self, root, decode_videos: bool = True, progress: bool = True, action_horizon: int | None = None
    ):
        self.ds = DatasetLayout(root)
        self.decode_videos = decode_videos
        self.progress = progress
        self.action_horizon = action_horizon
        self.findings: list[Finding] = []
        self.checked: Counter = Counter()
        self.skipped: Counter = Counter()  # (check, why) -> episodes
        self.leads: dict[int, int] = {}
        self.declared_absolute: bool | None = None  # modality.json's action `absolute` flag, when uniform

    def add(self, severity, check, episode, key, message) -> None:
        self.findings.append(Finding(severity, check, episode, key, message))

    def skip(self, check: str, why: str) -> None:
        self.skipped[(check, why)] += 1

    # ------------------------------------------------------------------ dataset-level
    def check_modality(self) -> None:
        self.checked["modality"] += 1
        mod = self.ds.modality
        if mod is None:
            if self.ds.version == "v2":
                self.add("error", "modality", None, "meta/modality.json", "missing; GR00T loaders need it")
            return
        for part, column in (("state", "observation.state"), ("action", "action")):
            for name, spec in mod.get(part, {}).items():
                col = spec.get("original_key", column)
                if col not in self.ds.features:
                    self.add(
                        "error", "modality", None, f"{part}.{name}", f"original_key {col!r} is not a feature"
                    )
                    continue
                width = int(np.prod(self.ds.features[col]["shape"]))
                if not 0 <= spec["start"] < spec["end"] <= width:
                    self.add(
                        "error",
                        "modality",
                        None,
                        f"{part}.{name}",
                        f"slice [{spec['start']}:{spec['end']}] does not fit {col!r} of width {width}",
                    )
        for name, spec in mod.get("video", {}).items():
            key = spec.get("original_key", f"observation.images.{name}")
            if key not in self.ds.features:
                self.add("error", "modality", None, f"video.{name}", f"original_key {key!r} is not a feature")
        flags = {spec.get("absolute", True) for part in ("action",) for spec in mod.get(part, {}).values()}
        self.declared_absolute = flags.pop() if len(flags) == 1 else None

    def check_episode_index(self) -> None:
        self.checked["episodes"] += 1
        idx = self.ds.episode_indices()
        if idx != list(range(len(idx))):
            self.add(
                "error",
                "episodes",
                None,
                "episode_index",
                f"episodes are {idx[:8]}..., expected 0..{len(idx) - 1}",
            )
        total = self.ds.info.get("total_episodes")
        if total is not None and int(total) != len(idx):
            self.add(
                "error", "episodes", None, "meta/info.json", f"total_episodes={total}, meta lists {len(idx)}"
            )

    # ------------------------------------------------------------------ per episode
    def check_episode(self, ep: int, conventions: dict) -> None:
        meta = self.ds.episode_meta(ep)
        try:
            rows = self.ds.episode_rows(ep)
        except FileNotFoundError as e:
            self.add("error", "files", ep, None, f"data file missing: {e}")
            return
        n = len(rows)
        self.checked["lengths"] += 1
        if int(meta["length"]) != n:
            self.add(
                "error", "lengths", ep, "length", f"meta says {meta['length']} frames, the data has {n} rows"
            )
        if self.ds.version == "v3":
            span = int(meta["dataset_to_index"]) - int(meta["dataset_from_index"])
            if span != n:
                self.add("error", "lengths", ep, "dataset_to_index", f"index span {span}, expected {n} rows")
        self._check_columns(ep, rows)
        self._check_tasks(ep, rows)
        self._check_timestamps(ep, rows)
        self._check_videos(ep, n)
        self._check_actions(ep, rows, conventions)
        self._check_state_jumps(ep, rows)
        if self.action_horizon is not None:
            self.checked["horizon"] += 1
            if n < self.action_horizon:
                self.add(
                    "warning",
                    "horizon",
                    ep,
                    "length",
                    f"{n} frames, shorter than the action horizon {self.action_horizon}: GR00T finds no "
                    f"valid timestep in it",
                )
        if self.ds.version == "v2":
            self.groot.add_episode(rows)

    def _check_columns(self, ep, rows) -> None:
        self.checked["widths"] += 1
        for key, feat in self.ds.features.items():
            if feat.get("dtype") in ("video", "image"):
                continue
            if key not in rows.columns:
                self.add("error", "widths", ep, key, "feature listed in info.json but no such column")
                continue
            values = column_values(rows, key) if len(rows) else np.zeros((0, 1))
            width = int(np.prod(feat["shape"]))
            if values.shape[1] != width:
                self.add(
                    "error",
                    "widths",
                    ep,
                    key,
                    f"rows have width {values.shape[1]}, info.json shape {feat['shape']}",
                )
            names = _names(feat)
            if names and len(names) != width:
                self.add("error", "widths", ep, key, f"{len(names)} names for width {width}")
            if np.issubdtype(values.dtype, np.floating):
                self.checked["finite"] += 1
                bad = ~np.isfinite(values)
                if bad.any():
                    r, c = np.argwhere(bad)[0]
                    label = names[c] if names and c < len(names) else c
                    self.add(
                        "error",
                        "finite",
                        ep,
                        key,
                        f"{int(bad.sum())} NaN/inf values, first at frame {r} dim {label}; expected finite",
                    )

    def _check_tasks(self, ep, rows) -> None:
        self.checked["tasks"] += 1
        cols = ["task_index"] + [c for c in rows.columns if c.startswith("annotation.")]
        for col in cols:
            if col not in rows.columns:
                self.add("error", "tasks", ep, col, "column missing")
                continue
            missing = sorted(set(int(v) for v in rows[col]) - set(self.ds.tasks))
            if missing:
                self.add(
                    "error",
                    "tasks",
                    ep,
                    col,
                    f"indices {missing} not in the task table (0..{max(self.ds.tasks, default=-1)})",
                )

    def _check_timestamps(self, ep, rows) -> None:
        self.checked["timestamps"] += 1
        if "timestamp" not in rows.columns or len(rows) == 0:
            self.add("error", "timestamps", ep, "timestamp", "column missing")
            return
        ts = rows["timestamp"].to_numpy(dtype=np.float64)
        d = np.diff(ts)
        step = 1.0 / self.ds.fps
        bad = np.flatnonzero(np.abs(d - step) > TIME_TOL_S)
        if len(bad):
            i = int(bad[0])
            self.add(
                "error",
                "timestamps",
                ep,
                "timestamp",
                f"step {d[i]:.4f} s between frames {i} and {i + 1}, expected {step:.4f} s (fps {self.ds.fps:g}); "
                f"{len(bad)} such steps",
            )
        if abs(ts[0]) > TIME_TOL_S:
            self.add(
                "error" if self.ds.version == "v3" else "warning",
                "timestamps",
                ep,
                "timestamp",
                f"starts at {ts[0]:.4f} s, expected 0.0 (frame_index / fps): frame lookup by timestamp is "
                f"shifted by {ts[0] * self.ds.fps:.2f} frames",
            )

    def _check_videos(self, ep, n) -> None:
        referenced = set()
        if self.ds.modality:
            referenced = {
                s.get("original_key", f"observation.images.{k}")
                for k, s in self.ds.modality.get("video", {}).items()
            }
        for key in self.ds.video_keys:
            self.checked["videos"] += 1
            try:
                video = self.ds.video(ep, key)
            except KeyError:
                self.add("error", "videos", ep, key, "no video span for this camera in meta/episodes")
                continue
            if not video.path.is_file():
                optional = self.ds.version == "v2" and self.ds.modality is not None and key not in referenced
                self.add(
                    "warning" if optional else "error",
                    "videos",
                    ep,
                    key,
                    f"{video.path.relative_to(self.ds.root)} missing"
                    + (" (not referenced by modality.json, so GR00T never reads it)" if optional else ""),
                )
                continue
            if not self.decode_videos:
                continue
            try:
                count = sum(1 for _ in decode_span(video, self.ds.fps))
            except Exception as e:  # a corrupt file: report it, keep checking the rest
                self.add("error", "videos", ep, key, f"does not decode: {e}")
                continue
            if count != n:
                self.add(
                    "error",
                    "videos",
                    ep,
                    key,
                    f"decodes to {count} frames, expected {n} (the episode's rows)",
                )

    def _check_state_jumps(self, ep, rows) -> None:
        if "observation.state" not in rows.columns or len(rows) < 2:
            self.skip("state_jump", "no observation.state, or fewer than 2 frames")
            return
        names = _names(self.ds.features["observation.state"]) or []
        joints = [(i, n) for i, n in enumerate(names) if n in JOINT_BY_KEY]
        if not joints:
            self.skip("state_jump", "observation.state names no G1 joint (e.g. 'kLeftElbow.q')")
            return
        state = column_values(rows, "observation.state")
        if state.shape[1] != len(names):
            return  # a width error is already reported
        self.checked["state_jump"] += 1
        cap = SafetyConfig().max_joint_speed
        limit = np.array([JUMP_SPEED_FACTOR * min(cap, JOINT_BY_KEY[n].velocity) for _, n in joints])
        speed = np.abs(np.diff(state[:, [i for i, _ in joints]], axis=0)) * self.ds.fps
        over = np.argwhere(speed > limit)
        if len(over):
            t, j = over[0]
            self.add(
                "error",
                "state_jump",
                ep,
                joints[j][1],
                f"moves {speed[t, j] / self.ds.fps:.3f} rad between frames {t} and {t + 1} "
                f"({speed[t, j]:.1f} rad/s, over {limit[j]:.1f}): a reset or a cut inside the episode? "
                f"{len({int(r) for r, _ in over})} such frames",
            )

    def _check_actions(self, ep, rows, conventions) -> None:
        if "action" not in rows.columns or "observation.state" not in rows.columns or len(rows) < 3:
            self.skip("action_offset", "no action/state column, or fewer than 3 frames")
            return
        s_names = _names(self.ds.features["observation.state"]) or []
        a_names = _names(self.ds.features["action"]) or []
        shared = [(s_names.index(n), a_names.index(n)) for n in a_names if n in s_names]
        if not shared:
            self.skip("action_offset", "state and action share no dimension name")
            return
        s_all, a_all = column_values(rows, "observation.state"), column_values(rows, "action")
        if s_all.shape[1] != len(s_names) or a_all.shape[1] != len(a_names):
            return  # a width error is already reported; names cannot be matched to columns
        s, a = s_all[:, [i for i, _ in shared]], a_all[:, [j for _, j in shared]]
        if not (np.isfinite(s).all() and np.isfinite(a).all()):
            return
        # Convention: absolute targets sit near the state; deltas sit near zero.
        big = np.median(np.abs(s), axis=0) > 0.05
        if big.any():
            err_abs = np.median(np.abs(a - s)[:, big])
            conventions[ep] = "absolute" if err_abs < 0.5 * np.median(np.abs(s)[:, big]) else "relative"
        # Offset: an absolute action at t is a target the state reaches later, so a_t matches
        # s_{t+k} best for some lead k >= 1; k <= 0 means actions lag the state (shifted data).
        max_lead = min(MAX_LEAD, (len(s) - 2) // 3)
        if conventions.get(ep, "absolute") != "absolute":
            self.skip("action_offset", "actions look relative (the lead is defined for absolute targets)")
            return
        if max_lead < 1:
            self.skip("action_offset", "episode shorter than 5 frames (no lead can be measured)")
            return
        self.checked["action_offset"] += 1
        err = {}
        for k in range(-max_lead, max_lead + 1):
            lo, hi = max(0, -k), min(len(s), len(s) - k)
            err[k] = float(np.mean(np.abs(a[lo:hi] - s[lo + k : hi + k])))
        lead = min(err, key=err.get)
        self.leads[ep] = lead
        if lead <= 0:
            self.add(
                "error",
                "action_offset",
                ep,
                "action",
                f"action_t matches state_t{lead:+d} best (mean error {err[lead]:.4f}), expected a lead k >= 1 "
                f"(action_t moves state_t toward state_t+1): actions look shifted late against the state",
            )

    def check_conventions(self, conventions: dict) -> None:
        self.checked["convention"] += 1
        if not conventions:
            return
        counts = Counter(conventions.values())
        majority = counts.most_common(1)[0][0]
        declared = self.declared_absolute
        expected = {True: "absolute", False: "relative", None: majority}[declared]
        for ep, conv in sorted(conventions.items()):
            if conv != expected:
                source = "modality.json" if declared is not None else f"the other {counts[expected]} episodes"
                self.add(
                    "error", "convention", ep, "action", f"looks {conv}, expected {expected} like {source}"
                )

    # ------------------------------------------------------------------ driver
    def run(self) -> list[Finding]:
        from .checks_groot import GrootLoaderChecks

        self.groot = GrootLoaderChecks(self)
        self.check_modality()
        self.check_episode_index()
        if self.ds.version == "v2":
            self.groot.check_meta()
        conventions: dict[int, str] = {}
        eps = self.ds.episode_indices()
        for ep in tqdm(eps, desc=f"checking {self.ds.root.name}", disable=not self.progress, unit="episode"):
            self.check_episode(ep, conventions)
        self.check_conventions(conventions)
        if self.ds.version == "v2":
            self.groot.check_quantiles()
        return self.findings

    def report(self) -> dict:
        errors = [f for f in self.findings if f.severity == "error"]
        return {
            "dataset": str(self.ds.root),
            "layout": self.ds.version,
            "episodes": len(self.ds.episodes),
            "checks_run": dict(self.checked),
            "checks_skipped": {f"{check}: {why}": n for (check, why), n in sorted(self.skipped.items())},
            "action_lead_steps": {
                "median": float(np.median(list(self.leads.values()))),
                "per_episode": self.leads,
            }
            if self.leads
            else None,
            "errors": len(errors),
            "warnings": len(self.findings) - len(errors),
            "findings": [asdict(f) for f in self.findings],
        }


def check_dataset(
    root, decode_videos: bool = True, progress: bool = True, action_horizon: int | None = None
) -> dict:
    checker = DatasetChecker(root, decode_videos, progress, action_horizon)
    checker.run()
    return checker.report()


def print_report(report: dict) -> None:
    for f in report["findings"]:
        print(Finding(**f))
    for why, n in report.get("checks_skipped", {}).items():
        print(f"SKIPPED [{why}] ({n} episode{'s' if n != 1 else ''})")
    checks = ", ".join(f"{k} x{v}" for k, v in report["checks_run"].items())
    verdict = "FAILED" if report["errors"] else "passed"
    print(
        f"{report['dataset']} ({report['layout']}, {report['episodes']} episodes): {verdict}, "
        f"{report['errors']} errors, {report['warnings']} warnings. Checks run: {checks}"
    )

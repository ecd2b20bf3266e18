"""Live view of a running policy with rerun (what LeRobot's `--display_data=true` uses).

`--display` opens a rerun viewer; `--display=<file.rrd>` records to a file instead (a headless
machine: open it later with `rerun file.rrd`). Entity paths, on the `time` timeline (seconds):
- `camera/<name>`: the frames the policy sees,
- `joints/commanded/<joint>` and `joints/measured/<joint>`: what was sent vs the robot's state,
- `policy/chunk`: 1 at each step a new chunk arrived, `policy/request_latency_ms`,
  (`neon serve --display`: per request, the state it was sent as measured and the chunk's first
  action as commanded, on the server's clock),
- `safety/intervention`: one text line per safety-layer intervention (kind: detail).
rerun-sdk comes with LeRobot's `viz` extra (`pip install 'lerobot[viz]'`).
"""

from __future__ import annotations

import numpy as np


class LiveView:
    def __init__(self, target: str, app: str = "neon"):
        try:
            import rerun as rr
        except ImportError as err:
            raise ImportError(
                "--display needs rerun-sdk: pip install 'lerobot[viz]' (LeRobot's own viewer dependency)"
            ) from err
        self.rr = rr
        self.rec = rr.RecordingStream(app)
        if target.endswith(".rrd"):
            self.rec.save(target)
        else:
            self.rec.spawn()

    def at(self, t: float) -> None:
        self.rec.set_time("time", duration=float(t))

    def frames(self, frames: dict) -> None:
        """Per camera one frame (H, W, 3) or (3, H, W), or a window of them (its newest is shown)."""
        for name, img in frames.items():
            if isinstance(img, list):
                img = img[-1]
            img = np.asarray(img)
            if img.ndim == 4:
                img = img[-1]
            if img.shape[0] == 3 and img.shape[-1] != 3:
                img = img.transpose(1, 2, 0)
            if img.dtype != np.uint8:
                img = (
                    (np.clip(img, 0, 1) * 255).astype(np.uint8) if img.max() <= 1.0 else img.astype(np.uint8)
                )
            self.rec.log(f"camera/{name.rsplit('.', 1)[-1]}", self.rr.Image(img))

    def joints(self, kind: str, names, values) -> None:
        for name, v in zip(names, np.asarray(values, dtype=np.float64), strict=True):
            self.rec.log(f"joints/{kind}/{name}", self.rr.Scalars(float(v)))

    def chunk(self, latency_s: float | None) -> None:
        self.rec.log("policy/chunk", self.rr.Scalars(1.0))
        if latency_s is not None:
            self.rec.log("policy/request_latency_ms", self.rr.Scalars(1e3 * latency_s))

    def interventions(self, notes: list[dict]) -> None:
        for n in notes:
            self.rec.log("safety/intervention", self.rr.TextLog(f"{n['kind']}: {n['detail']}"))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()

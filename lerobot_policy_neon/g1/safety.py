"""The one actuation boundary: every command Neon sends to a robot passes the safety layer.

`SafetyLayer` is the per-tick filter; `SafeActuator` is how a robot uses it: `neon_g1` and
`neon_g1_sim` `send_action` (so lerobot-record, lerobot-rollout and LeRobot's `robot_client`),
`neon deploy-sim` and the `NeonClient` examples all send through one. Its limits come from the
embodiment table beside it; its config is the robot config's `safety` field.

Per tick (control period dt): a fresh, finite, right-width target is clamped to the joint and
command limits from the embodiment table; without one the last safe command is held, and after the
watchdog timeout the robot is walked to its safe posture (stand pose, zero locomotion) at a gentle
speed. Whatever the target, the emitted command moves at most `max_speed * dt` per tick and changes
that step by at most `max_accel * dt^2` (velocity and acceleration limits). An E-stop or a fall
(IMU tilt beyond `fall_tilt_deg`) latches a hold with zero locomotion until `reset()`. Every
intervention is logged and kept in `interventions`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from prometheus_client import Counter

from .embodiment import COMMAND_BY_KEY, JOINT_BY_KEY, STAND_POSE, limits

log = logging.getLogger("neon.safety")
SAFETY_INTERVENTIONS = Counter(
    "neon_safety_interventions", "Safety-layer interventions (clamp, rate, stall, estop, fall...)", ["kind"]
)


@dataclass
class SafetyConfig:
    fps: float = 50.0
    max_joint_speed: float = 3.0  # rad/s, also capped by each joint's URDF velocity limit
    max_joint_accel: float = 40.0  # rad/s^2
    max_command_rate: float = 2.0  # m/s^2 and rad/s^2 for the locomotion commands
    watchdog_s: float = 0.25  # hold the last safe command this long without a fresh target
    damp_speed: float = 0.5  # rad/s toward the safe posture after the watchdog fires
    fall_tilt_deg: float = 45.0


class SafetyLayer:
    def __init__(
        self,
        names: list[str] | tuple[str, ...],
        config: SafetyConfig | None = None,
        initial: np.ndarray | None = None,
    ):
        self.names, self.cfg = list(names), config or SafetyConfig()
        self.lo, self.hi = (np.asarray(x, dtype=np.float64) for x in limits(self.names))
        dt = 1.0 / self.cfg.fps
        speed = np.array(
            [
                min(self.cfg.max_joint_speed, JOINT_BY_KEY[n].velocity)
                if n in JOINT_BY_KEY
                else self.cfg.max_command_rate
                for n in self.names
            ]
        )
        self.max_step = speed * dt
        accel = np.full(len(self.names), self.cfg.max_joint_accel)
        # joints: a limited change of the per-tick step (acceleration); commands are velocities
        # already, their rate limit above is their acceleration limit
        self.max_step_change = np.where(
            [n in JOINT_BY_KEY for n in self.names], accel * dt * dt, 2 * self.max_step
        )
        self.is_command = np.array([n in COMMAND_BY_KEY for n in self.names])
        self.safe = np.array([STAND_POSE.get(n, 0.0) if n in JOINT_BY_KEY else 0.0 for n in self.names])
        self.safe = np.clip(self.safe, self.lo, self.hi)
        self.damp_step = np.where(self.is_command, self.cfg.max_command_rate, self.cfg.damp_speed) * dt
        self.interventions: list[dict] = []
        self.reset(initial)

    def reset(self, current: np.ndarray | None = None) -> None:
        """Clear latches; start from the robot's current command (default: the safe posture)."""
        self.last = np.clip(
            np.asarray(current if current is not None else self.safe, dtype=np.float64), self.lo, self.hi
        )
        self.last_step = np.zeros_like(self.last)
        self.last_fresh: float | None = None
        self.latched: str | None = None
        self._damping = False

    def estop(self, now: float = 0.0) -> None:
        self.note(now, "estop", "E-stop pressed: holding with zero locomotion until reset()")
        self.latched = "estop"

    def note(self, now: float, kind: str, detail: str) -> None:
        self.interventions.append({"t": round(now, 4), "kind": kind, "detail": detail})
        SAFETY_INTERVENTIONS.labels(kind=kind).inc()
        log.warning("safety %s at t=%.3f: %s", kind, now, detail)

    def _valid(self, target, now: float) -> np.ndarray | None:
        if target is None:
            return None
        a = np.asarray(target, dtype=np.float64)
        if a.shape != (len(self.names),):
            self.note(now, "rejected", f"target has shape {a.shape}, expected ({len(self.names)},)")
            return None
        if not np.isfinite(a).all():
            self.note(now, "rejected", "target contains NaN or infinity")
            return None
        clipped = np.clip(a, self.lo, self.hi)
        if not np.array_equal(clipped, a):
            bad = [self.names[i] for i in np.flatnonzero(clipped != a)[:3]]
            self.note(now, "clamped", f"target outside limits on {bad}")
        return clipped

    def step(self, target, now: float, tilt_rad: float | None = None) -> np.ndarray:
        """One control tick: the command to send now (always finite, within every limit)."""
        if (
            tilt_rad is not None
            and self.latched is None
            and abs(tilt_rad) > math.radians(self.cfg.fall_tilt_deg)
        ):
            self.note(now, "fall", f"IMU tilt {math.degrees(tilt_rad):.0f} deg: holding until reset()")
            self.latched = "fall"
        fresh = None if self.latched else self._valid(target, now)
        if self.latched:
            desired = np.where(self.is_command, 0.0, self.last)
        elif fresh is not None:
            self.last_fresh, desired, self._damping = now, fresh, False
        elif self.last_fresh is not None and now - self.last_fresh <= self.cfg.watchdog_s:
            desired = self.last  # hold
        else:
            if not self._damping:
                self.note(
                    now,
                    "watchdog",
                    f"no fresh action for {self.cfg.watchdog_s} s: damping to the safe posture",
                )
                self._damping = True
            desired = self.last + np.clip(self.safe - self.last, -self.damp_step, self.damp_step)
        move = np.clip(desired - self.last, -self.max_step, self.max_step)
        move = np.clip(move, self.last_step - self.max_step_change, self.last_step + self.max_step_change)
        out = np.clip(self.last + move, self.lo, self.hi)
        self.last_step, self.last = out - self.last, out
        return out.copy()


def tilt_from_quaternion(w: float, x: float, y: float, z: float) -> float:
    """Angle (rad) between the body's up axis and the world's, from an IMU quaternion [w, x, y, z]."""
    norm = w * w + x * x + y * y + z * z
    if not norm > 0:
        return 0.0
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y) / norm)))


class SafeActuator:
    """A robot's actuation boundary: `submit` passes an action (dict by name, or a vector in `names`
    order) through the safety layer and sends the result with `send`. After the first action a
    watchdog thread ticks the layer whenever no action came for 1.5 control periods, so a stalled
    policy is held, then damped, as the layer's config says. `tilt()` (optional) gives the IMU tilt
    for the fall latch. Thread-safe: `send` is only ever called under the actuator's lock."""

    def __init__(
        self,
        names,
        config: SafetyConfig,
        send: Callable[[np.ndarray], None],
        *,
        tilt: Callable[[], float | None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.names, self.config, self.send, self.tilt, self.clock = list(names), config, send, tilt, clock
        self.layer = SafetyLayer(self.names, config)
        self.lock = threading.RLock()
        self._last_tick: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def interventions(self) -> list[dict]:
        return self.layer.interventions

    def reset(self, current: np.ndarray | None = None) -> None:
        """Start (again) from the robot's current command; clears the E-stop and fall latches."""
        with self.lock:
            self.layer.reset(current)
            self._last_tick = None

    def clear_latches(self) -> None:
        """Leave an E-stop or fall hold where the robot now is."""
        self.reset(self.layer.last)

    def vector(self, action) -> np.ndarray | None:
        """An action as the layer's target vector; a dict missing a name is rejected (logged)."""
        if not isinstance(action, dict):
            return action
        missing = [n for n in self.names if n not in action]
        if missing:
            self.layer.note(
                self.clock(), "rejected", f"action lacks {missing[:3]} of {len(self.names)} names"
            )
            return None
        try:
            return np.array([float(action[n]) for n in self.names])
        except (TypeError, ValueError):
            self.layer.note(self.clock(), "rejected", "action values are not numbers")
            return None

    def submit(self, action) -> np.ndarray:
        """One tick with a fresh action: the command sent (always finite and within every limit)."""
        with self.lock:
            target = self.vector(action)
            return self._tick(target)

    def _tick(self, target) -> np.ndarray:
        now = self.clock()
        cmd = self.layer.step(target, now, tilt_rad=self.tilt() if self.tilt else None)
        self.send(cmd)
        self._last_tick = now
        if self._thread is None:
            self._thread = threading.Thread(target=self._watch, name="neon-safety-watchdog", daemon=True)
            self._thread.start()
        return cmd

    def estop(self) -> None:
        """Latch a hold with zero locomotion until `reset()`; sent at once."""
        with self.lock:
            self.layer.estop(self.clock())
            if self._last_tick is not None:
                self._tick(None)

    def _watch(self) -> None:
        period = 1.0 / self.config.fps
        while not self._stop.wait(period / 2):
            with self.lock:
                if self._last_tick is not None and self.clock() - self._last_tick >= 1.5 * period:
                    self._tick(None)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        self._thread = None

"""The safety layer keeps every tick within limits whatever the policy sends."""

import numpy as np
import pytest

from lerobot_policy_neon.g1.embodiment import action_names, limits
from lerobot_policy_neon.g1.safety import SafetyConfig, SafetyLayer

NAMES = list(action_names("arms_only"))


def assert_tick_limits(layer, outputs):
    lo, hi = limits(NAMES)
    out = np.asarray(outputs)
    assert np.isfinite(out).all()
    assert (out >= lo - 1e-9).all() and (out <= hi + 1e-9).all()
    steps = np.diff(np.vstack([layer_start(layer), out]), axis=0)
    assert (np.abs(steps) <= layer.max_step + 1e-9).all(), "velocity limit broken"
    assert (np.abs(np.diff(steps, axis=0)) <= layer.max_step_change + 1e-9).all(), "acceleration limit broken"


def layer_start(layer):
    return layer.safe[None]


def test_garbage_targets_never_break_a_limit():
    rng = np.random.default_rng(0)
    layer = SafetyLayer(NAMES, SafetyConfig(fps=50))
    outs = []
    for k in range(500):
        kind = k % 5
        if kind == 0:
            target = rng.normal(0, 5, 17)  # far outside the joint limits
        elif kind == 1:
            target = np.full(17, np.nan)
        elif kind == 2:
            target = rng.normal(0, 1, 12)  # wrong width
        elif kind == 3:
            target = None
        else:
            target = layer.safe + rng.normal(0, 0.01, 17)
        outs.append(layer.step(target, k / 50))
    assert_tick_limits(layer, outs)
    kinds = {i["kind"] for i in layer.interventions}
    assert {"clamped", "rejected"} <= kinds


def test_watchdog_holds_then_damps_to_the_safe_posture():
    layer = SafetyLayer(NAMES, SafetyConfig(fps=50, watchdog_s=0.2))
    target = layer.safe.copy()
    target[0] += 0.5
    for k in range(50):
        layer.step(target, k / 50)  # reach the target
    held = layer.step(None, 1.0).copy()
    assert held[0] == pytest.approx(layer.safe[0] + 0.5, abs=0.05)
    outs = [layer.step(None, 1.0 + k / 50) for k in range(1, 200)]
    assert any(i["kind"] == "watchdog" for i in layer.interventions)
    assert outs[5][0] == pytest.approx(held[0], abs=1e-6)  # still holding inside the watchdog window
    assert abs(outs[-1][0] - layer.safe[0]) < 1e-6  # damped back to the stand pose


def test_estop_and_fall_latch_until_reset():
    layer = SafetyLayer(NAMES, SafetyConfig(fps=50))
    go = layer.safe + 0.3
    go[-3:] = 0.5  # walking commands
    for k in range(20):
        layer.step(go, k / 50)
    layer.estop(0.4)
    outs = [layer.step(go, 0.4 + k / 50) for k in range(50)]
    assert abs(outs[-1][-3:]).max() < 1e-9  # locomotion stopped
    assert np.allclose(outs[-1][:-3], outs[-2][:-3])  # arms hold, do not follow the target
    layer.reset(outs[-1])
    assert layer.step(go - 0.6, 2.0)[0] < outs[-1][0]  # following targets again after reset
    layer.step(go, 2.02, tilt_rad=np.radians(60))
    assert layer.latched == "fall" and any(i["kind"] == "fall" for i in layer.interventions)

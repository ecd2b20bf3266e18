"""Neon's cross-embodiment action space: each hand's motion relative to its previous pose.

Per chunk step k and hand: the position delta expressed in the hand's frame at step k-1
(R_{k-1}^T (p_k - p_{k-1})) and the relative rotation as a rotation vector (log(R_{k-1}^T R_k)); step
-1 is the hand pose of the current state (FK). Every column that is not an arm joint (waist, legs,
locomotion command) passes through as recorded. The G1 here has no hand joints, so there is no
gripper/hand-state column. Back to joint targets: the poses are chained from the current FK pose and
solved with IK step by step, each seeded with the previous solution.
"""

from __future__ import annotations

import mink
import numpy as np

from .kinematics import ARM_KEYS, SIDES, G1Kinematics

EEF_COMPONENTS = ("dx", "dy", "dz", "drx", "dry", "drz")


def relative_eef_names(joint_names: list[str] | tuple[str, ...]) -> list[str]:
    """The relative-EE layout for a joint-space layout: 6 values per hand, then the pass-through columns."""
    arm = {k for s in SIDES for k in ARM_KEYS[s]}
    return [f"{s}_eef.{c}" for s in SIDES for c in EEF_COMPONENTS] + [n for n in joint_names if n not in arm]


class RelativeEEF:
    """Converts (T, A) joint-target chunks to (T, R) relative-EE chunks and back, for one layout."""

    def __init__(self, joint_names: list[str] | tuple[str, ...]):
        self.joint_names = list(joint_names)
        self.kin = G1Kinematics(self.joint_names)
        arm = {k for s in SIDES for k in ARM_KEYS[s]}
        self.passthrough = [i for i, n in enumerate(self.joint_names) if n not in arm]
        self.names = relative_eef_names(self.joint_names)

    def to_relative(self, state: np.ndarray, chunk: np.ndarray) -> np.ndarray:
        """state (A,) in joint layout, chunk (T, A) absolute targets -> (T, R)."""
        prev = self.kin.fk(state)
        out = np.zeros((len(chunk), len(self.names)), dtype=np.float64)
        for k, row in enumerate(chunk):
            cur = self.kin.fk(row)
            for i, s in enumerate(SIDES):
                (p0, r0), (p1, r1) = prev[s], cur[s]
                out[k, 6 * i : 6 * i + 3] = r0.T @ (p1 - p0)
                out[k, 6 * i + 3 : 6 * i + 6] = mink.SO3.from_matrix(r0.T @ r1).log()
            out[k, 12:] = row[self.passthrough]
            prev = cur
        return out

    def to_absolute(self, state: np.ndarray, relative: np.ndarray) -> np.ndarray:
        """state (A,), relative chunk (T, R) -> (T, A) joint targets through IK."""
        pose = self.kin.fk(state)
        seed = np.asarray(state, dtype=np.float64).copy()
        out = np.zeros((len(relative), len(self.joint_names)), dtype=np.float64)
        for k, row in enumerate(relative):
            target = {}
            for i, s in enumerate(SIDES):
                p, r = pose[s]
                dp, drot = row[6 * i : 6 * i + 3], row[6 * i + 3 : 6 * i + 6]
                target[s] = (p + r @ dp, r @ mink.SO3.exp(np.asarray(drot, dtype=np.float64)).as_matrix())
            seed[self.passthrough] = row[12:]
            seed = self.kin.ik(target, seed)
            out[k] = seed
            pose = target
        return out


def relative_eef_stats(
    states: np.ndarray, actions: np.ndarray, episode_index: np.ndarray, joint_names: list[str], chunk: int
) -> dict[str, np.ndarray]:
    """Normalisation statistics of the relative-EE action as training sees it: for every frame t,
    the chunk of actions t..t+chunk-1 (copy-padded at the episode's end, like LeRobot) relative
    to state t. Returns mean/std/min/max/q01/q99 over all chunk steps."""
    conv = RelativeEEF(joint_names)
    rows = []
    for ep in np.unique(episode_index):
        idx = np.flatnonzero(episode_index == ep)
        for j, t in enumerate(idx):
            span = idx[np.minimum(np.arange(j, j + chunk), len(idx) - 1)]
            rows.append(conv.to_relative(states[t], actions[span]))
    x = np.concatenate(rows)
    return {
        "mean": x.mean(0),
        "std": x.std(0),
        "min": x.min(0),
        "max": x.max(0),
        "q01": np.quantile(x, 0.01, axis=0),
        "q99": np.quantile(x, 0.99, axis=0),
        "count": np.array([len(x)]),
    }

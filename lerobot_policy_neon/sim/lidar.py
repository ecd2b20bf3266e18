"""A head-mounted LiDAR stand-in: a fixed fan of rays cast with MuJoCo's mj_multiRay.

Points are (x, y, z, intensity) in the pelvis frame; a ray that hits nothing within range (or hits
the robot itself, which the real sensor's self-filter removes) is an all-zero row: padding, masked by
Neon's point encoder. Intensity is 1 / (1 + distance), a stand-in for return strength. The fan is
16 azimuths x 8 elevations (-60..+10 deg) = 128 rays, from the head camera's mount.
"""

from __future__ import annotations

import mujoco
import numpy as np

AZIMUTHS, ELEVATIONS = 16, 8
RANGE_M = 5.0


def ray_directions() -> np.ndarray:
    az = np.linspace(-np.pi, np.pi, AZIMUTHS, endpoint=False)
    el = np.radians(np.linspace(-60.0, 10.0, ELEVATIONS))
    a, e = np.meshgrid(az, el, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)


class HeadLidar:
    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.dirs_local = ray_directions()
        self.cam = model.camera("ego_view").id
        robot_root = model.body("pelvis").id
        self.robot_bodies = {b for b in range(model.nbody) if model.body_rootid[b] == robot_root}
        self.n = len(self.dirs_local)
        self._geom = np.zeros(self.n, dtype=np.int32)
        self._dist = np.zeros(self.n)

    def scan(self, data: mujoco.MjData) -> np.ndarray:
        m = self.model
        origin = data.cam_xpos[self.cam].copy()
        pelvis_rot = data.body("pelvis").xmat.reshape(3, 3)
        dirs = self.dirs_local @ pelvis_rot.T  # the fan turns with the robot
        mujoco.mj_multiRay(
            m, data, origin, dirs.reshape(-1), None, True, -1, self._geom, self._dist, None, self.n, RANGE_M
        )
        hit = (self._geom >= 0) & (self._dist > 0) & (self._dist < RANGE_M)
        hit &= ~np.isin(m.geom_bodyid[np.maximum(self._geom, 0)], list(self.robot_bodies))
        world = origin + dirs * self._dist[:, None]
        local = (world - data.body("pelvis").xpos) @ pelvis_rot
        points = np.zeros((self.n, 4), dtype=np.float32)
        points[hit, :3] = local[hit]
        points[hit, 3] = 1.0 / (1.0 + self._dist[hit])
        return points

"""Scene randomisation for synthetic data: sample concrete values from ranges, apply them to a scene.

`VariationRanges` holds the ranges (what a generation spec's `variations:` block sets); `sample`
draws one JSON-able dict of values from an rng; `apply_to_model` changes looks (colours, sizes,
light, camera) on the env's own copy of the model before a reset, `apply_to_scene` moves things
after the task placed them (workspace shift, distractors, size-corrected heights). Replaying an
episode with the same seed and values rebuilds the same scene: that is what provenance records.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import mujoco
import numpy as np

from .tasks import BLOCK_HALF, BOX_HALF, COLORS, TABLE_TOP, set_free_body

OBJECTS = ("block_red", "block_green", "block_blue", "box")
DISTRACTOR_REGION = ((0.42, 0.58), (0.26, 0.42))  # x range, |y| range on the table (m)


@dataclass
class VariationRanges:
    """Ranges; a zero width (or None) leaves that property at the scene's default."""

    object_color_jitter: float = 0.0  # max change per RGB channel of the objects (0..1)
    object_scale: tuple[float, float] = (1.0, 1.0)  # size factor of blocks and box
    workspace_shift: tuple[float, float] = (0.0, 0.0)  # max |dx|, |dy| (m) of objects + targets
    distractors: tuple[int, int] = (0, 0)  # spare blocks placed on the table (min, max)
    table_colors: list[list[float]] = field(default_factory=list)  # RGB choices ([] = default)
    floor_color_jitter: float = 0.0
    light_intensity: tuple[float, float] = (1.0, 1.0)  # factor on the key light
    light_shift: float = 0.0  # max move of the key light (m)
    camera_shift: float = 0.0  # max move of the head camera (m), per axis
    camera_tilt_deg: float = 0.0  # max extra pitch/yaw of the head camera
    camera_fovy: tuple[float, float] | None = None  # vertical field of view range (deg)

    @classmethod
    def names(cls) -> list[str]:
        return [f.name for f in fields(cls)]

    def to_dict(self) -> dict:
        return asdict(self)


def _u(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


def sample(ranges: VariationRanges, rng: np.random.Generator) -> dict:
    r = ranges
    j = r.object_color_jitter
    v = {
        "object_rgb_delta": {o: [_u(rng, -j, j) for _ in range(3)] for o in OBJECTS} if j else {},
        "object_scale": _u(rng, *r.object_scale),
        "workspace_shift": [
            _u(rng, -r.workspace_shift[0], r.workspace_shift[0]),
            _u(rng, -r.workspace_shift[1], r.workspace_shift[1]),
        ],
        "n_distractors": int(rng.integers(r.distractors[0], r.distractors[1] + 1)),
        "distractor_seed": int(rng.integers(2**31)),
        "table_rgb": list(r.table_colors[int(rng.integers(len(r.table_colors)))]) if r.table_colors else None,
        "floor_rgb_delta": [_u(rng, -r.floor_color_jitter, r.floor_color_jitter) for _ in range(3)],
        "light_intensity": _u(rng, *r.light_intensity),
        "light_shift": [_u(rng, -r.light_shift, r.light_shift) for _ in range(3)],
        "camera_shift": [_u(rng, -r.camera_shift, r.camera_shift) for _ in range(3)],
        "camera_tilt_deg": [_u(rng, -r.camera_tilt_deg, r.camera_tilt_deg) for _ in range(2)],
        "camera_fovy": _u(rng, *r.camera_fovy) if r.camera_fovy else None,
    }
    return v


class ModelDefaults:
    """The model's original looks, so each reset applies its values from the same baseline."""

    def __init__(self, model: mujoco.MjModel):
        self.geom_rgba = model.geom_rgba.copy()
        self.geom_size = model.geom_size.copy()
        self.mat_rgba = model.mat_rgba.copy()
        self.light_diffuse = model.light_diffuse.copy()
        self.light_pos = model.light_pos.copy()
        self.cam_pos = model.cam_pos.copy()
        self.cam_quat = model.cam_quat.copy()
        self.cam_fovy = model.cam_fovy.copy()

    def restore(self, model: mujoco.MjModel) -> None:
        for name, value in vars(self).items():
            getattr(model, name)[:] = value


def _object_geom(model, body: str) -> int | None:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    return None if bid < 0 else int(model.body_geomadr[bid])


def _rotate(quat: np.ndarray, axis: np.ndarray, deg: float) -> np.ndarray:
    dq = np.zeros(4)
    mujoco.mju_axisAngle2Quat(dq, axis, np.radians(deg))
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, quat, dq)
    return out


def apply_to_model(model: mujoco.MjModel, defaults: ModelDefaults, v: dict) -> None:
    defaults.restore(model)
    for body in OBJECTS:
        g = _object_geom(model, body)
        if g is None:
            continue
        model.geom_size[g] = defaults.geom_size[g] * v["object_scale"]
        if body in v["object_rgb_delta"]:
            model.geom_rgba[g, :3] = np.clip(defaults.geom_rgba[g, :3] + v["object_rgb_delta"][body], 0, 1)
    for mat, key in (("table", "table_rgb"), ("floor", None)):
        mid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, mat)
        if mid < 0:
            continue
        if key and v[key] is not None:
            model.mat_rgba[mid, :3] = v[key]
        elif key is None:
            model.mat_rgba[mid, :3] = np.clip(defaults.mat_rgba[mid, :3] + v["floor_rgb_delta"], 0, 1)
    lid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_LIGHT, "key")
    if lid >= 0:
        model.light_diffuse[lid] = defaults.light_diffuse[lid] * v["light_intensity"]
        model.light_pos[lid] = defaults.light_pos[lid] + v["light_shift"]
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "ego_view")
    if cid >= 0:
        model.cam_pos[cid] = defaults.cam_pos[cid] + v["camera_shift"]
        pitch, yaw = v["camera_tilt_deg"]
        q = _rotate(defaults.cam_quat[cid], np.array([1.0, 0, 0]), pitch)
        model.cam_quat[cid] = _rotate(q, np.array([0, 1.0, 0]), yaw)
        if v["camera_fovy"] is not None:
            model.cam_fovy[cid] = v["camera_fovy"]


def _on_table(pos) -> bool:
    return pos[0] > -1.0  # parked objects and hidden markers sit behind the robot at x <= -2


def apply_to_scene(model, data, task, v: dict) -> None:
    """After `task.reset`: shift objects, markers and the task's targets; lift scaled objects so
    they rest on the table; place distractor blocks the task does not use."""
    if task.scene != "table":
        return
    d = np.array([*v["workspace_shift"], 0.0])
    lift = {b: (v["object_scale"] - 1.0) * (BOX_HALF[2] if b == "box" else BLOCK_HALF) for b in OBJECTS}
    for body in OBJECTS:
        adr = model.jnt_qposadr[model.body(body).jntadr[0]]
        if _on_table(data.qpos[adr : adr + 3]):
            data.qpos[adr : adr + 3] += d + [0, 0, lift[body]]
    for m in range(model.nmocap):
        if _on_table(data.mocap_pos[m]):
            data.mocap_pos[m] += d
    task.shift(d)
    spare = [f"block_{c}" for c in COLORS if f"block_{c}" not in task.objects()]
    rng = np.random.default_rng(v["distractor_seed"])
    for body in spare[: v["n_distractors"]]:
        (x0, x1), (y0, y1) = DISTRACTOR_REGION
        y = rng.uniform(y0, y1) * rng.choice([-1.0, 1.0])
        set_free_body(model, data, body, (rng.uniform(x0, x1), y, TABLE_TOP + BLOCK_HALF * v["object_scale"]))


def _pair(key: str, value, kind=float) -> tuple:
    if not (isinstance(value, list | tuple) and len(value) == 2):
        raise ValueError(f"variations.{key}: expected [low, high], got {value!r}")
    lo, hi = (kind(x) for x in value)
    if lo > hi:
        raise ValueError(f"variations.{key}: low {lo} > high {hi}")
    return lo, hi


def ranges_from_dict(d: dict) -> VariationRanges:
    """Validate a `variations:` block; errors name the key and what was expected."""
    if not isinstance(d, dict):
        raise ValueError(
            f"variations: expected a mapping of {VariationRanges.names()}, got {type(d).__name__}"
        )
    unknown = sorted(set(d) - set(VariationRanges.names()))
    if unknown:
        raise ValueError(f"variations: unknown keys {unknown}; expected some of {VariationRanges.names()}")
    kw = {}
    for key, value in d.items():
        if key in ("object_scale", "light_intensity", "camera_fovy", "workspace_shift"):
            kw[key] = None if value is None and key == "camera_fovy" else _pair(key, value)
        elif key == "distractors":
            kw[key] = _pair(key, value, int)
            if not 0 <= kw[key][0] <= kw[key][1] <= 3:
                raise ValueError(f"variations.distractors: expected 0 <= min <= max <= 3, got {value!r}")
        elif key == "table_colors":
            if not all(isinstance(c, list | tuple) and len(c) == 3 for c in value):
                raise ValueError(
                    f"variations.table_colors: expected a list of [r, g, b] in 0..1, got {value!r}"
                )
            kw[key] = [[float(x) for x in c] for c in value]
        else:
            if not isinstance(value, int | float) or value < 0:
                raise ValueError(f"variations.{key}: expected a number >= 0, got {value!r}")
            kw[key] = float(value)
    if "object_scale" in kw and not 0.5 <= kw["object_scale"][0] <= kw["object_scale"][1] <= 1.5:
        raise ValueError(
            f"variations.object_scale: expected within [0.5, 1.5], got {list(kw['object_scale'])}"
        )
    return VariationRanges(**kw)


def load_ranges(source) -> VariationRanges:
    """A VariationRanges, a dict (a `variations:` block), or a YAML file holding either a whole
    generation spec (its `variations:` block is used) or just the block."""
    if isinstance(source, VariationRanges):
        return source
    if isinstance(source, str):
        import yaml

        with open(source) as f:
            loaded = yaml.safe_load(f) or {}
        source = loaded.get("variations", loaded) if isinstance(loaded, dict) else loaded
    return ranges_from_dict(source)

"""The data-soup recipe: which datasets go in, how each maps onto the G1 layout, and in what mixture.

```yaml
name: g1_gr1_soup
repo_id: neon/g1_gr1_soup      # the output dataset's id
control_mode: arms_only        # the G1 joint layout every source is mapped onto
fps: 10                        # every source is resampled to this rate
image_size: 128                # every camera is resized to this square
camera: ego_view               # the output camera: observation.images.<camera>
seed: 0
sources:
  - name: sim_push
    root: outputs/sim_push     # a LeRobot v3 dataset (GR00T v2 data: `neon groot import` first)
    camera: observation.images.ego_view
    weight: 1.0                # episodes drawn = round(weight x episodes in the source)
  - name: gr1
    root: outputs/gr1_v3
    camera: observation.images.ego_view
    weight: 2.0                # above 1: episodes repeat
    map:                       # G1 column: source column, or {from, scale, offset}
      kLeftElbow.q: {from: left_arm.3, scale: -1.0}
```
A source without `map` must already carry the G1 layout's names. With a `map`, only the mapped
columns are valid: the others are filled with the stand pose (0 for locomotion commands) and
flagged invalid in the per-frame `action_mask`, so no joint index of another robot is ever pasted
into a G1 column by position.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ..g1.embodiment import CONTROL_MODES

RECIPE_KEYS = {"name", "repo_id", "control_mode", "fps", "image_size", "camera", "seed", "sources"}
SOURCE_KEYS = {"name", "root", "camera", "weight", "map"}
MAP_KEYS = {"from", "scale", "offset"}


class RecipeError(ValueError):
    """A recipe field is wrong; the message names it."""


@dataclass(frozen=True)
class ColumnMap:
    source: str
    scale: float = 1.0
    offset: float = 0.0


@dataclass
class Source:
    name: str
    root: Path
    camera: str
    weight: float = 1.0
    columns: dict[str, ColumnMap] | None = None  # None: the source already has the G1 layout


@dataclass
class Recipe:
    name: str
    repo_id: str
    control_mode: str
    fps: int
    image_size: int
    camera: str
    seed: int
    sources: list[Source] = field(default_factory=list)


def _unknown(where: str, data: dict, allowed: set[str]) -> None:
    extra = sorted(set(data) - allowed)
    if extra:
        raise RecipeError(f"{where}: unknown keys {extra}; expected some of {sorted(allowed)}")


def _column(where: str, target: str, spec, targets: tuple[str, ...]) -> ColumnMap:
    if target not in targets:
        raise RecipeError(f"{where}.map: {target!r} is not a G1 column; expected one of {list(targets)}")
    if isinstance(spec, str):
        return ColumnMap(spec)
    if not isinstance(spec, dict) or "from" not in spec:
        raise RecipeError(f"{where}.map.{target}: expected a source column name or {{from, scale, offset}}")
    _unknown(f"{where}.map.{target}", spec, MAP_KEYS)
    return ColumnMap(str(spec["from"]), float(spec.get("scale", 1.0)), float(spec.get("offset", 0.0)))


def parse_recipe(data: dict, base: Path | None = None) -> Recipe:
    """Validate a recipe dict; relative roots resolve against `base` (the recipe's folder)."""
    if not isinstance(data, dict):
        raise RecipeError("the recipe must be a mapping")
    _unknown("recipe", data, RECIPE_KEYS)
    for key in ("name", "sources"):
        if key not in data:
            raise RecipeError(f"recipe: missing {key!r}")
    mode = data.get("control_mode", "arms_only")
    if mode not in CONTROL_MODES:
        raise RecipeError(f"recipe.control_mode: {mode!r}; expected one of {list(CONTROL_MODES)}")
    targets = CONTROL_MODES[mode]
    fps, image = int(data.get("fps", 10)), int(data.get("image_size", 128))
    if fps <= 0 or image <= 0:
        raise RecipeError(f"recipe: fps ({fps}) and image_size ({image}) must be > 0")
    if not isinstance(data["sources"], list) or not data["sources"]:
        raise RecipeError("recipe.sources: expected a non-empty list")
    sources, names = [], set()
    for i, s in enumerate(data["sources"]):
        where = f"sources[{i}]"
        if not isinstance(s, dict):
            raise RecipeError(f"{where}: expected a mapping")
        _unknown(where, s, SOURCE_KEYS)
        for key in ("name", "root", "camera"):
            if key not in s:
                raise RecipeError(f"{where}: missing {key!r}")
        if s["name"] in names:
            raise RecipeError(f"{where}.name: {s['name']!r} is used twice")
        names.add(s["name"])
        weight = float(s.get("weight", 1.0))
        if weight <= 0:
            raise RecipeError(f"{where}.weight: {weight} must be > 0")
        root = Path(s["root"])
        if base is not None and not root.is_absolute():
            root = base / root
        columns = None
        if s.get("map") is not None:
            if not isinstance(s["map"], dict) or not s["map"]:
                raise RecipeError(f"{where}.map: expected a non-empty mapping of G1 column -> source column")
            columns = {t: _column(where, t, spec, targets) for t, spec in s["map"].items()}
        sources.append(Source(str(s["name"]), root, str(s["camera"]), weight, columns))
    return Recipe(
        name=str(data["name"]),
        repo_id=str(data.get("repo_id", f"neon/{data['name']}")),
        control_mode=mode,
        fps=fps,
        image_size=image,
        camera=str(data.get("camera", "ego_view")),
        seed=int(data.get("seed", 0)),
        sources=sources,
    )


def load_recipe(path: str | Path) -> Recipe:
    path = Path(path)
    return parse_recipe(yaml.safe_load(path.read_text()), base=path.parent)

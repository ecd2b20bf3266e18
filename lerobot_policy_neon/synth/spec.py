"""Generation spec (YAML) for `neon synth generate`, validated with errors that name the field.

name: reach_varied
seed: 0
control_mode: arms_only      # arms_only | upper_body | whole_body
fps: 10
image_size: 128
cameras: [ego_view]
tasks:
  - task: reach
    episodes: 100
    templates: ["touch the red ball with your {hand} hand"]   # optional; {hand} / {color}
variations: {object_color_jitter: 0.1, object_scale: [0.9, 1.1], distractors: [0, 2], ...}
keep_failures: false         # failed expert rollouts are retried with a new seed
max_attempts: 5
episodes_per_part: 10        # unit of parallel work and of resumption
every_instruction: false     # each scene once per thing its instruction could name
"""

from __future__ import annotations

import hashlib
import json
import string
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..g1.embodiment import CONTROL_MODES
from ..sim.tasks import TASKS
from ..sim.variations import VariationRanges, ranges_from_dict

CAMERAS = ("ego_view",)


def placeholders(task: str) -> set[str]:
    """The fields a task fills in its instruction templates ({hand}, {color}, {object}, ...)."""
    cls = TASKS[task]
    return {
        f
        for tpl in (*cls.templates, *cls.heldout_templates)
        for _, f, _, _ in string.Formatter().parse(tpl)
        if f
    }


@dataclass
class TaskSpec:
    task: str
    episodes: int
    templates: list[str] | None = None


@dataclass
class SynthSpec:
    name: str
    tasks: list[TaskSpec]
    seed: int = 0
    control_mode: str = "arms_only"
    fps: int = 10
    image_size: int = 128
    cameras: list[str] = field(default_factory=lambda: list(CAMERAS))
    variations: VariationRanges = field(default_factory=VariationRanges)
    keep_failures: bool = False
    max_attempts: int = 5
    episodes_per_part: int = 10
    policy: str | None = None  # a checkpoint folder to roll instead of the scripted expert
    settle_steps: int = 3  # steps recorded after success (the IDM labels a step from the next frame)
    # record each scene once per thing its instruction could name (the same scene, told to touch
    # each of the four objects, ...): only the words then tell the demonstrations of a scene apart
    every_instruction: bool = False

    def to_dict(self) -> dict:
        d = asdict(self)
        d["variations"] = self.variations.to_dict()
        return d

    @property
    def hash(self) -> str:
        """Content hash of everything that changes the generated data."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def _expect(cond: bool, where: str, msg: str) -> None:
    if not cond:
        raise ValueError(f"{where}: {msg}")


def _task_spec(i: int, t) -> TaskSpec:
    where = f"tasks[{i}]"
    _expect(isinstance(t, dict), where, f"expected a mapping with task, episodes[, templates], got {t!r}")
    unknown = sorted(set(t) - {"task", "episodes", "templates"})
    _expect(not unknown, where, f"unknown keys {unknown}; expected task, episodes, templates")
    name = t.get("task")
    _expect(name in TASKS, f"{where}.task", f"{name!r} is not a task; expected one of {sorted(TASKS)}")
    n = t.get("episodes")
    _expect(isinstance(n, int) and n > 0, f"{where}.episodes", f"expected a positive integer, got {n!r}")
    templates = t.get("templates")
    if templates is not None:
        _expect(
            isinstance(templates, list) and templates and all(isinstance(x, str) for x in templates),
            f"{where}.templates",
            f"expected a non-empty list of strings, got {templates!r}",
        )
        allowed = placeholders(name)
        for k, tpl in enumerate(templates):
            used = {f for _, f, _, _ in string.Formatter().parse(tpl) if f is not None}
            bad = sorted(used - allowed)
            _expect(
                not bad,
                f"{where}.templates[{k}]",
                f"placeholders {bad} are not filled by {name!r}; it fills {sorted(allowed) or 'none'}",
            )
    return TaskSpec(name, n, templates)


def spec_from_dict(d: dict) -> SynthSpec:
    _expect(isinstance(d, dict), "spec", f"expected a mapping, got {type(d).__name__}")
    allowed = {f for f in SynthSpec.__dataclass_fields__}
    unknown = sorted(set(d) - allowed)
    _expect(not unknown, "spec", f"unknown keys {unknown}; expected some of {sorted(allowed)}")
    _expect(isinstance(d.get("name"), str) and d["name"], "name", "expected a non-empty string")
    tasks = d.get("tasks")
    _expect(isinstance(tasks, list) and tasks, "tasks", "expected a non-empty list of {task, episodes}")
    kw = {k: v for k, v in d.items() if k not in ("tasks", "variations")}
    mode = kw.get("control_mode", "arms_only")
    _expect(mode in CONTROL_MODES, "control_mode", f"{mode!r}; expected one of {sorted(CONTROL_MODES)}")
    for key in ("seed", "fps", "image_size", "max_attempts", "episodes_per_part", "settle_steps"):
        if key in kw:
            _expect(
                isinstance(kw[key], int) and kw[key] >= (0 if key in ("seed", "settle_steps") else 1),
                key,
                f"expected an integer, got {kw[key]!r}",
            )
    if kw.get("policy") is not None:
        _expect(
            (Path(kw["policy"]) / "config.json").is_file(),
            "policy",
            f"{kw['policy']!r} is not a checkpoint folder (no config.json); omit it to use the scripted expert",
        )
    if "cameras" in kw:
        bad = [c for c in kw["cameras"] if c not in CAMERAS]
        _expect(not bad, "cameras", f"{bad} are not sim cameras; expected some of {list(CAMERAS)}")
    spec = SynthSpec(
        tasks=[_task_spec(i, t) for i, t in enumerate(tasks)],
        variations=ranges_from_dict(d.get("variations") or {}),
        **kw,
    )
    if mode == "whole_body":
        for t in spec.tasks:
            _expect(
                TASKS[t.task].whole_body_ok,
                f"tasks[{t.task}]",
                "needs the locomotion commands; not in whole_body",
            )
    return spec


def load_spec(path: str | Path) -> SynthSpec:
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"spec {path} not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not valid YAML: {e}") from e
    try:
        return spec_from_dict(data)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from e

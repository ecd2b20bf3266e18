"""The package's import graph: no cycles (counting imports inside functions), `g1/` below `sim/`,
and a robot side that imports with neither torch nor LeRobot nor transformers."""

import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "lerobot_policy_neon"
ROBOT_SIDE = ("serving.client", "g1.safety", "serving.wire", "g1.embodiment")


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _imports(path: Path, modules: set[str]) -> set[str]:
    """Package modules imported anywhere in the file (module level or inside functions)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules:
                t = t.rpartition(".")[0]
            if t and t != name and t != "lerobot_policy_neon":
                found.add(t)
    return found


def _graph() -> dict[str, set[str]]:
    files = [p for p in PKG.rglob("*.py") if "assets" not in p.parts]
    modules = {_module_name(p) for p in files}
    return {_module_name(p): _imports(p, modules) for p in files}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return stack[stack.index(n) :] + [n]
            if n not in state and (found := visit(n)):
                return found
        state[m] = 2
        stack.pop()
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_import_cycles():
    assert _cycle(_graph()) is None, f"import cycle: {' -> '.join(_cycle(_graph()))}"


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_g1_imports_only_downward():
    upward = {
        m: sorted(d for d in deps if not d.startswith("lerobot_policy_neon.g1"))
        for m, deps in _graph().items()
        if m.startswith("lerobot_policy_neon.g1")
    }
    assert not any(upward.values()), f"g1/ imports other layers: {upward}"


def test_robot_side_imports_without_torch_lerobot_or_transformers():
    code = (
        "import sys\n"
        + "".join(f"import lerobot_policy_neon.{m}\n" for m in ROBOT_SIDE)
        + "print(sorted(m for m in ('torch', 'lerobot', 'transformers', 'torchvision') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


FIRST_IMPORTS = [
    "g1.safety",  # light: LeRobot comes later
    "configuration_neon",  # each of these imports LeRobot itself, mid-way through its own import
    "processor_eef",
    "modeling_neon",
    "sim.env_config",
]
CHECK_REGISTRY = (
    "from lerobot.envs.configs import EnvConfig\n"
    "from lerobot.robots.config import RobotConfig\n"
    "from lerobot.configs.policies import PreTrainedConfig\n"
    "from lerobot.processor import ProcessorStepRegistry\n"
    "steps = ProcessorStepRegistry.list()\n"
    "print(PreTrainedConfig.get_choice_class('neon').__name__, EnvConfig.get_choice_class('neon_g1').__name__,"
    " RobotConfig.get_choice_class('neon_g1_sim').__name__, RobotConfig.get_choice_class('neon_g1').__name__,"
    " 'neon_task_processor' in steps, 'neon_relative_eef_actions' in steps)"
)


def test_every_registration_holds_whichever_module_is_imported_first():
    procs = {
        m: subprocess.Popen(
            [sys.executable, "-c", f"import lerobot_policy_neon.{m}\n{CHECK_REGISTRY}"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for m in FIRST_IMPORTS
    }
    for m, proc in procs.items():
        out, err = proc.communicate(timeout=300)
        assert out.split() == [
            "NeonConfig",
            "NeonG1EnvConfig",
            "NeonG1SimConfig",
            "NeonG1Config",
            "True",
            "True",
        ], f"importing lerobot_policy_neon.{m} first: {out}{err[-2000:]}"


def test_serve_refuses_an_open_bind_before_loading_anything():
    code = (
        "import sys\n"
        "from lerobot_policy_neon.cli import main\n"
        "try:\n"
        "    main(['serve', '--policy.path', '/no/such/checkpoint', '--host', '0.0.0.0'])\n"
        "except SystemExit as exit:\n"
        "    print(exit.code)\n"
        "print(sorted(m for m in ('torch', 'lerobot') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = out.stdout.strip().splitlines()
    assert "without --token" in lines[0] and lines[-1] == "[]", out.stdout + out.stderr

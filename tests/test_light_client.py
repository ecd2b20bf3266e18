"""The robot side from an install that carries neither torch nor LeRobot: a fresh venv with only
numpy, msgpack, httpx, Pillow and prometheus-client, the package installed with --no-deps, drives a
real `neon serve` app on loopback through NeonClient and the safety layer."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from serving_helpers import save_tiny_checkpoint

from lerobot_policy_neon.evaluation.checkpoint import load_policy
from lerobot_policy_neon.serving.background import ServerThread
from lerobot_policy_neon.serving.server import PolicyWorker, build_app

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]
LIGHT_DEPS = ["numpy", "msgpack", "httpx", "pillow", "prometheus-client"]


def test_robot_side_runs_from_an_install_without_torch_or_lerobot(tmp_path):
    venv = tmp_path / "robot"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = str(venv / "bin" / "python")
    deps = subprocess.run([py, "-m", "pip", "install", "-q", *LIGHT_DEPS], capture_output=True, text=True)
    if deps.returncode:  # the one thing outside this repo: a package registry
        pytest.skip(f"no package registry reachable: {deps.stderr[-300:]}")
    src = tmp_path / "src"  # a copy: building in the checkout would leave build/ behind
    shutil.copytree(
        REPO / "lerobot_policy_neon",
        src / "lerobot_policy_neon",
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    subprocess.run([py, "-m", "pip", "install", "-q", "--no-deps", str(src)], check=True, capture_output=True)
    ckpt = save_tiny_checkpoint(tmp_path / "ckpt")
    code = (
        "import sys\n"
        "import numpy as np\n"
        "from lerobot_policy_neon.g1.safety import SafetyConfig, SafetyLayer\n"
        "from lerobot_policy_neon.serving.client import NeonClient\n"
        "client = NeonClient(sys.argv[1], task='reach the red marker')\n"
        "chunk = client.predict_chunk({'ego_view': np.zeros((64, 64, 3), np.uint8)}, np.zeros(17))\n"
        "cmd = SafetyLayer(client.names, SafetyConfig(fps=10)).step(chunk[0], 0.0)\n"
        "heavy = sorted(m for m in ('torch', 'lerobot', 'transformers') if m in sys.modules)\n"
        "print(chunk.shape, bool(np.isfinite(cmd).all()), heavy)\n"
    )
    with ServerThread(build_app(PolicyWorker(*load_policy(ckpt)))) as server:
        out = subprocess.run(
            [py, "-c", code, server.url], capture_output=True, text=True, cwd=tmp_path, timeout=120
        )
    assert out.stdout.strip() == "(16, 17) True []", out.stdout + out.stderr[-3000:]

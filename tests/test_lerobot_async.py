"""LeRobot's own async inference drives a Neon checkpoint: `neon policy-server` (LeRobot's
PolicyServer with neon allowed) + LeRobot's unmodified `robot_client` on the sim G1, over gRPC on
loopback. Real processes, real sockets; only the robot is simulated."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from serving_helpers import save_tiny_checkpoint

from lerobot_policy_neon.serving.background import free_port

pytestmark = pytest.mark.slow
BIN = Path(sys.executable).parent


def test_launcher_adds_neon_to_lerobots_policy_list():
    from lerobot.async_inference import constants

    from lerobot_policy_neon.serving.lerobot_async import allow_neon

    allow_neon()
    assert "neon" in constants.SUPPORTED_POLICIES and "act" in constants.SUPPORTED_POLICIES


def test_lerobot_robot_client_drives_neon_through_policy_server(tmp_path):
    ckpt = save_tiny_checkpoint(tmp_path / "ckpt")
    port = free_port()
    env = {**os.environ, "MUJOCO_GL": "egl"}
    server_log = tmp_path / "server.log"
    with open(server_log, "w") as log:
        server = subprocess.Popen(
            [str(BIN / "neon"), "policy-server", "--host=127.0.0.1", f"--port={port}", "--fps=10"],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
        )
    try:
        time.sleep(3)
        client_args = [
            sys.executable, "-m", "lerobot.async_inference.robot_client",
            "--robot.type=neon_g1_sim", "--robot.task=reach", "--robot.image_size=64",
            f"--server_address=127.0.0.1:{port}", "--policy_type=neon", f"--pretrained_name_or_path={ckpt}",
            "--actions_per_chunk=16", "--fps=10", "--task=reach the red dot with the left hand",
        ]  # fmt: skip
        client = subprocess.Popen(client_args, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, env=env)
        try:  # the client runs until stopped: stop it once the server has answered 5 chunks
            deadline = time.monotonic() + 240  # generous: a loaded 2-core machine is slow to start both
            while time.monotonic() < deadline and client.poll() is None:
                if len(re.findall(r"Action chunk #(\d+) generated", server_log.read_text())) >= 5:
                    break
                time.sleep(1)
            assert client.poll() is None, f"robot_client exited with {client.returncode}"
        finally:
            client.terminate()
            client.wait(timeout=30)
        text = server_log.read_text()
        chunks = re.findall(r"Action chunk #(\d+) generated", text)
        assert len(chunks) >= 5, text[-3000:]
        assert "action shape: torch.Size([1, 16, 17])" in text
        assert "not supported" not in text
    finally:
        server.terminate()
        server.wait(timeout=30)

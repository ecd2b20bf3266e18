"""A small saved Neon checkpoint and request builders for the serving tests."""

from __future__ import annotations

import base64
import contextlib
import io
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import torch
from helpers import features
from lerobot.configs.types import FeatureType, PolicyFeature
from PIL import Image

from lerobot_policy_neon.configuration_neon import NeonConfig
from lerobot_policy_neon.modeling_neon import NeonPolicy
from lerobot_policy_neon.processor_neon import make_neon_pre_post_processors

CAM = "observation.images.ego_view"


def save_tiny_checkpoint(
    path,
    head_type: str = "golf",
    eef_and_lidar: bool = False,
    backbone: str = "tiny:torchvision",
    image_size: int = 64,
):
    """With `eef_and_lidar`, the policy requires `observation.eef_state` and `observation.lidar`."""
    torch.manual_seed(0)
    inp, out = features()
    extra = {}
    if eef_and_lidar:
        inp["observation.eef_state"] = PolicyFeature(FeatureType.STATE, (14,))
        inp["observation.lidar"] = PolicyFeature(FeatureType.STATE, (128, 4))
        extra = {"use_eef_state": True, "use_lidar": True, "required_modalities": ["eef_state", "lidar"]}
    cfg = NeonConfig(
        backbone=backbone,
        image_size=image_size,
        hidden_dim=64,
        n_heads=4,
        device="cpu",
        input_features=inp,
        output_features=out,
        head_type=head_type,
        noise_seed=0,
        **extra,
    )
    policy = NeonPolicy(cfg).eval()
    ones = np.ones(17, np.float32)
    stats = {k: {"mean": ones * 0.1, "std": ones * 0.3} for k in ("observation.state", "action")}
    if eef_and_lidar:
        stats["observation.eef_state"] = {"mean": np.zeros(14, np.float32), "std": np.ones(14, np.float32)}
    pre, post = make_neon_pre_post_processors(cfg, stats)
    for obj in (policy, pre, post):
        obj.save_pretrained(path)
    return path


def frame(seed=0, size=64) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 255, (size, size, 3), dtype=np.uint8)


def encoded(img: np.ndarray, fmt: str) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format=fmt.upper())
    return buf.getvalue()


def request(encoding="png", binary=False, window=False, state=None) -> dict:
    img = frame()
    if encoding == "raw":
        doc = {"encoding": "raw", "data": img.tobytes(), "shape": list(img.shape)}
    else:
        doc = {"encoding": encoding, "data": encoded(img, encoding)}
    if not binary:
        doc["data"] = base64.b64encode(doc["data"]).decode()
    return {
        "task": "reach the red marker",
        "observation": {
            CAM: [doc] * 4 if window else doc,
            "observation.state": state if state is not None else [0.1] * 17,
        },
    }


@contextlib.contextmanager
def neon_serve(*args: str, startup_s: float = 180):
    """The real `neon serve` CLI in a subprocess on a free loopback port; yields its URL once
    /health answers. Its output goes to a file, not a pipe (an unread pipe fills and blocks the
    server); a server that exits or stays silent for `startup_s` fails the test with that output,
    and one that ignores SIGTERM is killed, so no server outlives its test."""
    import tempfile

    from lerobot_policy_neon.serving.background import free_port

    port = free_port()
    exe = Path(sys.executable).with_name("neon")
    url = f"http://127.0.0.1:{port}"
    with tempfile.TemporaryFile() as log:
        proc = subprocess.Popen(
            [str(exe), "serve", *args, f"--port={port}"], stdout=log, stderr=subprocess.STDOUT
        )

        def output() -> str:
            log.seek(0)
            return log.read().decode(errors="replace")[-4000:]

        try:
            deadline = time.monotonic() + startup_s
            while not _answers(f"{url}/health"):
                if proc.poll() is not None:
                    raise AssertionError(f"neon serve exited with {proc.returncode}:\n{output()}")
                if time.monotonic() > deadline:
                    raise AssertionError(
                        f"neon serve did not answer /health in {startup_s:.0f} s:\n{output()}"
                    )
                time.sleep(0.5)
            yield url
        finally:
            proc.terminate()
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(15)
                raise AssertionError(f"neon serve ignored SIGTERM for 15 s:\n{output()}") from None


def _answers(url: str) -> bool:
    try:
        return httpx.get(url, timeout=5).status_code == 200
    except httpx.HTTPError:
        return False

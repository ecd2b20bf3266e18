"""strands-robots provider: create_policy("neon", host, port) returns chunks from a real `neon serve`
on loopback, in the strands Policy contract (one dict per step, python floats, named keys)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip(
    "strands_robots",
    reason="strands-robots is not installed: it is the optional [strands] extra (pip install 'lerobot_policy_neon[strands]'; make test installs it with [dev])",
)

from serving_helpers import save_tiny_checkpoint  # noqa: E402

from lerobot_policy_neon.evaluation.checkpoint import load_policy  # noqa: E402
from lerobot_policy_neon.g1.embodiment import action_names  # noqa: E402
from lerobot_policy_neon.serving.background import ServerThread  # noqa: E402
from lerobot_policy_neon.serving.server import PolicyWorker, build_app  # noqa: E402


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    ckpt = save_tiny_checkpoint(tmp_path_factory.mktemp("strands") / "ckpt")
    with ServerThread(build_app(PolicyWorker(*load_policy(ckpt)))) as srv:
        yield srv


def test_create_policy_neon_returns_named_chunks(server):
    from strands_robots.policies import create_policy

    import lerobot_policy_neon.serving.strands_provider  # noqa: F401  registers "neon"

    policy = create_policy("neon", host="127.0.0.1", port=server.port)
    assert policy.provider_name == "neon"
    names = list(action_names("arms_only"))
    rgb = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    obs = {"observation.images.ego_view": rgb, "observation.state": np.zeros(17)}
    steps = policy.get_actions_sync(obs, "reach the red dot with the left hand")
    assert len(steps) == 16 and list(steps[0]) == names
    assert all(isinstance(v, float) and np.isfinite(v) for v in steps[0].values())
    # per-joint state keys work too and give the same chunk for the same (reset) window
    policy.reset()
    by_key = policy.get_actions_sync(
        {"ego_view": rgb, **dict.fromkeys(names, 0.0)}, "reach the red dot with the left hand"
    )
    policy.reset()
    again = policy.get_actions_sync(obs, "reach the red dot with the left hand")
    assert by_key == again
    policy.set_robot_state_keys(names[:2])
    assert list(policy.get_actions_sync(obs, "x")[0]) == names[:2]
    with pytest.raises(ValueError, match="not actions of this Neon policy"):
        policy.set_robot_state_keys(["kLeftKnee.q"])
    with pytest.raises(KeyError, match="lacks per-joint keys"):
        policy.get_actions_sync({"ego_view": rgb}, "x")

"""`neon policy-server`: LeRobot's own async-inference PolicyServer, with Neon on its policy list.

LeRobot's server (lerobot.async_inference.policy_server) loads only the policy types named in
`lerobot.async_inference.constants.SUPPORTED_POLICIES` and does not import plugins. This launcher
imports Neon (registering `--policy.type=neon`), adds "neon" to that list and hands its arguments to
LeRobot's `serve` unchanged, so LeRobot's own `robot_client` drives a Neon checkpoint:

    neon policy-server --host=127.0.0.1 --port=8080
    python -m lerobot.async_inference.robot_client --robot.type=neon_g1_sim --server_address=127.0.0.1:8080 \\
        --policy_type=neon --pretrained_name_or_path=<checkpoint> --actions_per_chunk=16 --task="..."

Note that LeRobot's async inference exchanges pickled objects over gRPC (its design, not Neon's):
run it only between machines you trust. `neon serve` is the pickle-free HTTP alternative.
"""

from __future__ import annotations

import sys


def allow_neon() -> list[str]:
    from lerobot.async_inference import constants

    import lerobot_policy_neon  # noqa: F401  registers the neon policy and the G1 robots

    if "neon" not in constants.SUPPORTED_POLICIES:
        constants.SUPPORTED_POLICIES.append("neon")  # the server module holds this same list object
    return constants.SUPPORTED_POLICIES


def main(argv: list[str]) -> int:
    try:
        from lerobot.async_inference import policy_server
    except ImportError as e:  # grpcio comes with lerobot[async]
        raise SystemExit(f"LeRobot's async inference needs grpcio ({e}); pip install 'lerobot[async]'") from e
    allow_neon()
    sys.argv = ["neon policy-server", *argv]  # LeRobot's draccus parser reads sys.argv
    policy_server.serve()
    return 0

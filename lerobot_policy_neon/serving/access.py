"""Who may reach `neon serve`: loopback unauthenticated, anything else only with a bearer token.
Light (standard library only) so the CLI refuses a bad start before anything heavy loads."""

from __future__ import annotations

import ipaddress


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, token: str | None) -> None:
    """Raise SystemExit naming the fix when `host` is not loopback and no token is set."""
    if not is_loopback(host) and not token:
        raise SystemExit(
            f"refusing to bind {host} without --token: only loopback may be served unauthenticated"
        )

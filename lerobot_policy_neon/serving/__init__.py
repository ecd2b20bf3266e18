"""Serving: `neon serve` (HTTP server), `NeonClient` (robot side), the safety layer, `neon deploy-sim`."""

"""Synthetic data engine: randomised generation, inverse-dynamics labels, physics filtering."""

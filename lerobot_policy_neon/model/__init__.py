"""Neon's networks: frozen backbones, modality encoders and action heads."""

"""Evaluation: open-loop metrics, plots and benchmark helpers."""

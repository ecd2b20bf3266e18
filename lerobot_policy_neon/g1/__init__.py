"""Unitree G1 embodiment: joint table, control modes, kinematics."""

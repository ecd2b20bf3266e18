"""G1 MuJoCo simulation: our own MJCF, tasks, scripted expert, gymnasium env and LeRobot EnvConfig."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must be set before mujoco is imported
os.environ.setdefault("SVT_LOG", "0")  # the AV1 encoder otherwise prints its banner for every video

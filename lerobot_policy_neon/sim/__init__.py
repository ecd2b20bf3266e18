"""G1 MuJoCo simulation: tasks, scripted expert, gymnasium env, LeRobot EnvConfig and the sim robot."""

"""Neon's observation keys beyond LeRobot's standard ones (`lerobot.utils.constants`: OBS_STATE,
OBS_IMAGES, ACTION), defined once. No imports: the robot side and the sim use them too."""

OBS_EEF = "observation.eef_state"  # both hands' position + quaternion in the pelvis frame (14)
OBS_LIDAR = "observation.lidar"  # (points, 4): xyz + intensity from the head LiDAR
OBS_AUDIO = "observation.audio"  # 16 kHz mono window
OBS_ROBOT_STATE = "observation.robot_state"  # how LeRobot's preprocess_observation passes the env's extras

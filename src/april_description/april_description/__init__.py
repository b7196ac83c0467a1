"""The APRIL cell described once: kinematics, URDF, gripper and sensors, models, names."""

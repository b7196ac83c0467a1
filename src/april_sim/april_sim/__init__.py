"""The APRIL cell simulator: a pybullet PUMA 560 with six infrared proximity sensors."""

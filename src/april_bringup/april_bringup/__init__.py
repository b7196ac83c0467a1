"""Composes the APRIL cell: the ROS-free closed loop (``offline``); nothing depends on it."""

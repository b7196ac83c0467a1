"""Shared test set-up: the node-test harness plugin (tests/ros_harness.py) and pytester."""

pytest_plugins = ["ros_harness", "pytester"]

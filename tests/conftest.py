"""Shared test set-up: the node-test harness plugin (tests/ros_harness.py), the slow
machine estimate (tests/slow_machine.py) and pytester."""

pytest_plugins = ["ros_harness", "slow_machine", "pytester"]

"""The numbers the pure cores use are the ones april_interfaces' messages define.

The cores cannot import message packages (tests/test_layering.py), so they keep their own
copies of the constants; this checks each copy against the message, name by name.
"""

import pytest

import april_spmodel as sp
from april_control import compliance
from april_description import robot_states
from april_interfaces.msg import ComplianceStatus, Feature, RobotStatus
from april_sim import simulation

ROBOT = ("IDLE", "MOVING", "SLOWED", "SINGULARITY", "JOINT_LIMIT", "CONTACT", "BAD_COMMAND")
OUTCOMES = ("DISABLED", "ACTIVE", "SATURATED", "INVALID_READING", "MISSING_READING", "STALE")
FEATURE_CONSTANTS = ("VERTEX", "EDGE", "PLANE")


@pytest.mark.parametrize("name", ROBOT)
def test_robot_states_are_robot_status_states(name):
    assert getattr(robot_states, name) == getattr(RobotStatus, name)
    assert getattr(simulation, name) == getattr(RobotStatus, name)
    assert robot_states.NAMES[getattr(RobotStatus, name)] == name.lower()


@pytest.mark.parametrize("name", OUTCOMES)
def test_compliance_outcomes_are_compliance_status_states(name):
    assert getattr(compliance, name) == getattr(ComplianceStatus, name)
    assert compliance.OUTCOME_NAMES[getattr(ComplianceStatus, name)] == name.lower()


@pytest.mark.parametrize("name", FEATURE_CONSTANTS)
def test_feature_kinds_are_feature_kinds(name):
    assert getattr(sp, name) == getattr(Feature, name)
    assert sp.KIND_NAMES[getattr(Feature, name)] == name.lower()


def test_every_constant_of_the_messages_is_covered():
    def constants(msg):
        return {n for n in dir(msg) if n.isupper() and isinstance(getattr(msg, n), int)}

    assert constants(RobotStatus) == set(ROBOT)
    assert constants(ComplianceStatus) == set(OUTCOMES)
    assert constants(Feature) == set(FEATURE_CONSTANTS)


def test_robot_faults_name_a_stop_and_leave_a_moving_robot_alone():
    assert robot_states.fault(robot_states.MOVING, "x") == ""
    assert robot_states.fault(robot_states.SLOWED, "slowed") == ""
    assert robot_states.fault(robot_states.IDLE, "") == ""
    assert robot_states.fault(robot_states.JOINT_LIMIT, "joint 5") == "joint 5"
    assert robot_states.fault(robot_states.BAD_COMMAND, "") == "the robot stopped"
    assert robot_states.fault(robot_states.CONTACT, "") == "the robot touched something"
    assert robot_states.fault(robot_states.SINGULARITY, "cond 61") == "cond 61"

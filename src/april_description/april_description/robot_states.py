"""The robot's states, as every driver of the cell reports them (pure Python).

The simulator sets them and the sensing sequences read them; april_interfaces/msg/
RobotStatus numbers them the same (tests/test_interfaces.py checks that they match).
"""

IDLE, MOVING, SLOWED, SINGULARITY, JOINT_LIMIT, CONTACT, BAD_COMMAND = range(7)
NAMES = ("idle", "moving", "slowed", "singularity", "joint_limit", "contact", "bad_command")

#: States in which the robot has stopped and cannot go on with a motion (a contact is one
#: too, and is told apart: it is latched until the driver is reset).
STOPPED = (SINGULARITY, JOINT_LIMIT, BAD_COMMAND)


def fault(state: int, detail: str) -> str:
    """Why a robot in ``state`` cannot go on with a motion (``detail``, or a default
    sentence), or ``""`` while it can (IDLE, MOVING, SLOWED)."""
    if state == CONTACT:
        return detail or "the robot touched something"
    if state in STOPPED:
        return detail or "the robot stopped"
    return ""

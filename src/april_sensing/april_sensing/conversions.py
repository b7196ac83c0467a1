"""Between SenseFeature goals and the sensing core (no node, no spinning).

The server and the ``sense`` client both read and write goals through here; features go
through april_ros.messages, which the recognition reads them with too.
"""


import numpy as np

import april_spmodel as sp
from april_description import puma560
from april_interfaces.action import SenseFeature
from april_ros import messages
from april_sensing import observations as ob
from april_sensing.goals import Goal, check_goal
from april_sensing.runner import DriverSample

#: A sensor of the cell that a driver state does not carry reads this (REP 117: no valid
#: reading), as a beam that returned too little does.
NOT_REPORTED = ob.Reading(float("nan"), float("nan"))


def driver_sample(state, sensors, compliance_time: float | None = None) -> DriverSample:
    """The runner's view of one april_interfaces/DriverState message.

    Parameters
    ----------
    state : april_interfaces.msg.DriverState
        The driver's report of one control period.
    sensors : iterable of str
        The cell's sensors; one the state carries no reading of reads NaN (NOT_REPORTED).
    compliance_time : float or None
        Stamp (s) of the compliance controller's latest status.

    Raises
    ------
    ValueError
        The state's range arrays differ in length or name a sensor twice.
    """
    p, q = state.tool_pose.position, state.tool_pose.orientation
    reported = messages.readings(state.ranges)
    joints = None
    if len(state.joint_position) == len(puma560.JOINT_NAMES):
        joints = np.array(state.joint_position)
    return DriverSample(
        stamp=messages.nanoseconds(state.header.stamp), position=[p.x, p.y, p.z],
        quaternion=[q.x, q.y, q.z, q.w], pose_covariance=state.tool_pose_covariance,
        ranges={n: ob.Reading(*reported[n]) if n in reported else NOT_REPORTED
                for n in sensors},
        robot_state=state.robot_state, robot_detail=state.robot_detail, joints=joints,
        compliance_time=compliance_time, opening=float(state.gripper_opening))


def goal_from_msg(goal, settings) -> Goal:
    """Check a SenseFeature goal message; raises SensingError(BAD_GOAL) naming the field."""
    pose = goal.hypothesis.pose
    previous = None
    if goal.has_previous:
        prev = goal.previous
        p = prev.pose.pose
        previous = (prev.kind, [p.position.x, p.position.y, p.position.z],
                    [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w],
                    list(prev.spmodel_covariance))
    return check_goal(
        goal.kind, [pose.position.x, pose.position.y, pose.position.z],
        [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w],
        list(goal.hypothesis.covariance), goal.length, goal.standoff, goal.speed_limit,
        messages.seconds(goal.timeout), settings, previous, opening=goal.opening,
        width=goal.width)


def goal_msg(kind: int, hypothesis, cov, length: float = 0.0, standoff: float = 0.05,
             speed_limit: float = 0.0, timeout: float = 0.0, opening: float = 0.0,
             width: float = 0.0) -> SenseFeature.Goal:
    """A SenseFeature goal for a hypothesis location (6,) in world and its Cov(e) (6, 6);
    ``timeout`` in s (0: the server's), ``opening`` and ``width`` in m (0: the server
    chooses, unknown)."""
    goal = SenseFeature.Goal(kind=kind, length=float(length), standoff=float(standoff),
                             speed_limit=float(speed_limit), opening=float(opening),
                             width=float(width),
                             hypothesis=messages.pose_with_covariance_msg(
                                 *sp.to_pose_with_covariance(hypothesis, cov)))
    goal.timeout = messages.time_from_nanoseconds(int(round(timeout * 1e9)))
    return goal

"""Between SenseFeature goals and the sensing core (no node, no spinning).

The server and the ``sense`` client both read and write goals through here; features go
through april_ros.messages, which the recognition reads them with too.
"""


import april_spmodel as sp
from april_interfaces.action import SenseFeature
from april_ros import messages
from april_sensing.strategies import Goal, check_goal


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
        messages.seconds(goal.timeout), settings, previous)


def goal_msg(kind: int, hypothesis, cov, length: float = 0.0, standoff: float = 0.05,
             speed_limit: float = 0.0, timeout: float = 0.0) -> SenseFeature.Goal:
    """A SenseFeature goal for a hypothesis location (6,) in world and its Cov(e) (6, 6);
    ``timeout`` in s (0: the server's)."""
    goal = SenseFeature.Goal(kind=kind, length=float(length), standoff=float(standoff),
                             speed_limit=float(speed_limit),
                             hypothesis=messages.pose_with_covariance_msg(
                                 *sp.to_pose_with_covariance(hypothesis, cov)))
    goal.timeout = messages.time_from_nanoseconds(int(round(timeout * 1e9)))
    return goal

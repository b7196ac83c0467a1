"""Between april_interfaces messages and the sensing core (no node, no spinning).

The server and the ``sense`` client both read goals and write features through here.
"""

import numpy as np
from geometry_msgs.msg import Point, PoseWithCovarianceStamped
from std_msgs.msg import Header

from april_description import messages, names
from april_interfaces.action import SenseFeature
from april_interfaces.msg import Feature
from april_sensing import spmodel as sp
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
    position, quaternion, ros_cov = sp.to_pose_with_covariance(hypothesis, cov)
    goal = SenseFeature.Goal(kind=kind, length=float(length), standoff=float(standoff),
                             speed_limit=float(speed_limit))
    pose = goal.hypothesis.pose
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (
        float(v) for v in quaternion)
    goal.hypothesis.covariance = [float(v) for v in np.ravel(ros_cov)]
    goal.timeout = messages.time_from_nanoseconds(int(round(timeout * 1e9)))
    return goal


def feature_msg(feature, feature_id: int, stamp) -> Feature:
    """A core Feature as april_interfaces/Feature, in the world frame."""
    position, quaternion, ros_cov = sp.to_pose_with_covariance(feature.x, feature.cov)
    msg = Feature(header=Header(stamp=stamp, frame_id=names.WORLD_FRAME), kind=feature.kind,
                  id=feature_id)
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = (
        float(v) for v in position)
    (msg.pose.pose.orientation.x, msg.pose.pose.orientation.y, msg.pose.pose.orientation.z,
     msg.pose.pose.orientation.w) = (float(v) for v in quaternion)
    msg.pose.covariance = [float(v) for v in np.ravel(ros_cov)]
    msg.spmodel_covariance = [float(v) for v in np.ravel(feature.cov)]
    msg.support_points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                          for p in feature.points]
    return msg


def feature_pose(msg: Feature) -> PoseWithCovarianceStamped:
    """The pose and ROS covariance of a Feature message, for tools that show poses."""
    return PoseWithCovarianceStamped(header=msg.header, pose=msg.pose)


def feature_from_msg(msg: Feature):
    """``(kind, x, cov)`` of a Feature message: the location vector and Cov(e)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    x, _ = sp.from_pose_with_covariance([p.x, p.y, p.z], [q.x, q.y, q.z, q.w],
                                        np.zeros((6, 6)))
    return msg.kind, x, np.reshape(np.asarray(msg.spmodel_covariance, dtype=float), (6, 6))

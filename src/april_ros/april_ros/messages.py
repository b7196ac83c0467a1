"""Conversions between numpy arrays and the ROS messages the nodes share.

Imports only message packages (no rclpy): twists as (6,) arrays ``(vx, vy, vz, wx, wy,
wz)`` (m/s, rad/s), times as seconds or integer nanoseconds, poses as (4, 4) homogeneous
transforms or a position (m) and a quaternion ``(qx, qy, qz, qw)``.
"""

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseWithCovariance, PoseWithCovarianceStamped, Twist
from std_msgs.msg import Header

import april_spmodel as sp
from april_interfaces.msg import Feature


def stamp(seconds: float) -> Time:
    """A builtin_interfaces/Time of ``seconds`` (>= 0)."""
    whole = int(np.floor(seconds))
    return Time(sec=whole, nanosec=int(round((seconds - whole) * 1e9)) % 1_000_000_000)


def seconds(time: Time) -> float:
    return time.sec + time.nanosec * 1e-9


def nanoseconds(time: Time) -> int:
    return time.sec * 1_000_000_000 + time.nanosec


def time_from_nanoseconds(ns: int) -> Time:
    """A builtin_interfaces/Time of ``ns`` integer nanoseconds (exact)."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def readings(sample) -> dict:
    """``sensor name -> (range m, variance m^2)`` of an april_interfaces/RangeSample.

    Raises
    ------
    ValueError
        Its arrays differ in length, or a sensor is named twice.
    """
    names_, ranges, variances = sample.sensors, sample.range, sample.variance
    if not len(names_) == len(ranges) == len(variances):
        raise ValueError(f"RangeSample: {len(names_)} sensors, {len(ranges)} ranges and "
                         f"{len(variances)} variances")
    out = {n: (float(r), float(v)) for n, r, v in zip(names_, ranges, variances, strict=True)}
    if len(out) < len(names_):
        raise ValueError(f"RangeSample: a sensor named twice in {list(names_)}")
    return out


def fill_twist(msg: Twist, v) -> Twist:
    """Set a geometry_msgs/Twist's six components from a (6,) array; returns ``msg``."""
    (msg.linear.x, msg.linear.y, msg.linear.z,
     msg.angular.x, msg.angular.y, msg.angular.z) = np.asarray(v, dtype=float).tolist()
    return msg


def twist_array(msg: Twist) -> np.ndarray:
    """The (6,) array of a geometry_msgs/Twist."""
    return np.array([msg.linear.x, msg.linear.y, msg.linear.z,
                     msg.angular.x, msg.angular.y, msg.angular.z])


def pose_msg(t) -> Pose:
    """A geometry_msgs/Pose of a (4, 4) homogeneous transform (m)."""
    t = np.asarray(t, dtype=float)
    return pose_from(t[:3, 3], sp.rotation_to_quaternion(t[:3, :3]))


def pose_from(position, quaternion) -> Pose:
    """A geometry_msgs/Pose of a position (3,) (m) and a quaternion (4,) (x, y, z, w)."""
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (
        float(v) for v in quaternion)
    return pose


def pose_with_covariance_msg(position, quaternion, ros_covariance) -> PoseWithCovariance:
    """A geometry_msgs/PoseWithCovariance: position (m), quaternion (x, y, z, w) and the
    (6, 6) ROS covariance (header frame's axes), row-major."""
    return PoseWithCovariance(pose=pose_from(position, quaternion),
                              covariance=[float(v) for v in np.ravel(ros_covariance)])


def feature_msg(feature, feature_id: int, stamp, frame: str = "world") -> Feature:
    """A sensed feature (``kind``, ``x`` (6,), ``cov`` (6, 6) Cov(e), ``points`` (n, 3);
    april_sensing.goals.Feature) as april_interfaces/Feature in ``frame``."""
    msg = Feature(header=Header(stamp=stamp, frame_id=frame), kind=feature.kind,
                  id=feature_id,
                  pose=pose_with_covariance_msg(*sp.to_pose_with_covariance(feature.x,
                                                                            feature.cov)))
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

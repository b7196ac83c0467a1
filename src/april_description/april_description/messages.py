"""Conversions between numpy arrays and the ROS messages the nodes share.

Imports only message packages (no rclpy): twists as (6,) arrays ``(vx, vy, vz, wx, wy,
wz)`` (m/s, rad/s), times as seconds or integer nanoseconds.
"""

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist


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


def twist_msg(v) -> Twist:
    """A geometry_msgs/Twist of a (6,) array."""
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.linear.z = (float(x) for x in v[:3])
    msg.angular.x, msg.angular.y, msg.angular.z = (float(x) for x in v[3:])
    return msg


def twist_array(msg: Twist) -> np.ndarray:
    """The (6,) array of a geometry_msgs/Twist."""
    return np.array([msg.linear.x, msg.linear.y, msg.linear.z,
                     msg.angular.x, msg.angular.y, msg.angular.z])

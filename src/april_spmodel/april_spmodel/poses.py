"""Between SPmodel covariances and the ROS ``geometry_msgs/PoseWithCovariance`` form.

``PoseWithCovariance.covariance`` perturbs the pose by a translation ``dp`` and a rotation
vector ``dw`` in the *header* frame's fixed axes: ``p' = p + dp``, ``R' = exp([dw]) R``.
To first order ``dp = R d`` and ``dw = R delta`` for ``e = (d, delta)``, so ``Cov_ros = A
Cov(e) A^T`` with ``A = diag(R, R)``: a linear, exact and invertible map. Pure numpy: the
message packages are the nodes' business (april_ros.messages fills the messages).
"""

import math

import numpy as np

from april_spmodel.rotations import (
    angles_to_rotation,
    quaternion_to_rotation,
    rotation_to_angles,
    rotation_to_quaternion,
)
from april_spmodel.validation import check_array, check_covariance, check_location


def _rotation_blocks(r: np.ndarray) -> np.ndarray:
    a = np.zeros((6, 6))
    a[:3, :3] = r
    a[3:, 3:] = r
    return a


def covariance_to_ros(rotation, cov) -> np.ndarray:
    """``A Cov(e) A^T``, ``A = diag(R, R)``: the ROS form of a covariance of a frame's
    differential location, without the checks of ``to_pose_with_covariance`` (for a
    covariance already checked, as the cell's positioning error a driver reports every
    period).

    Parameters
    ----------
    rotation : ndarray, shape (3, 3)
        The frame's rotation R in the header frame W.
    cov : ndarray, shape (6, 6)
        Cov(e) in the frame's own axes (m^2, m rad, rad^2).

    Returns
    -------
    ndarray, shape (6, 6)
        In W's fixed axes.
    """
    a = _rotation_blocks(rotation)
    return a @ cov @ a.T


def to_pose_with_covariance(x, cov):
    """A location and its SPmodel covariance in the ROS PoseWithCovariance form.

    Parameters
    ----------
    x : array_like, shape (6,)
        Location of frame F in the header frame W (m, rad).
    cov : array_like, shape (6, 6)
        Cov(e) of its differential location in F (m^2, m rad, rad^2).

    Returns
    -------
    position : ndarray, shape (3,)
        m, in W.
    quaternion : ndarray, shape (4,)
        ``(qx, qy, qz, qw)``, unit, qw >= 0.
    ros_covariance : ndarray, shape (6, 6)
        Over (x, y, z, rotation about X, Y, Z) of W's fixed axes; fill the message's
        ``covariance`` with ``ros_covariance.ravel()`` (row-major).
    """
    x = check_location(x, "x")
    cov = check_covariance(cov, "cov")
    r = angles_to_rotation(x[3:])
    return x[:3].copy(), rotation_to_quaternion(r), covariance_to_ros(r, cov)


def from_pose_with_covariance(position, quaternion, ros_covariance):
    """The inverse of ``to_pose_with_covariance``.

    Parameters
    ----------
    position : array_like, shape (3,)
    quaternion : array_like, shape (4,)
        ``(qx, qy, qz, qw)``; a norm within 1e-3 of 1 is normalized, others are refused.
    ros_covariance : array_like, shape (6, 6) or (36,)

    Returns
    -------
    x : ndarray, shape (6,)
    cov : ndarray, shape (6, 6)
        Cov(e) in the frame's own axes.
    """
    p = check_array(position, (3,), "position")
    q = check_array(quaternion, (4,), "quaternion")
    norm = math.sqrt(float(q @ q))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"quaternion {q} is not a unit quaternion (norm {norm:.6g})")
    c = np.asarray(ros_covariance, dtype=float)
    if c.shape == (36,):
        c = c.reshape(6, 6)
    c = check_covariance(c, "ros_covariance")
    r = quaternion_to_rotation(q / norm)
    a = _rotation_blocks(r)
    return np.concatenate([p, rotation_to_angles(r)]), a.T @ c @ a

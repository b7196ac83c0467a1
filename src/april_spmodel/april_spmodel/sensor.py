"""The proximity sensor model, eq. (7): a sensed frame in the world, with the robot's
positioning error and the measurement device's error.
"""

import numpy as np

from april_spmodel.locations import differential_jacobian, oplus
from april_spmodel.validation import check_covariance, check_location


def sensed_frame(x_robot, cov_robot, x_in_robot, cov_in_robot):
    """A frame measured from the robot, in the world: the general form of eq. (7).

    ``^W x_F = (^W x_R (+) ^R e_r) (+) (^R x_F (+) ^F e_m)``, so ``^W x_F = ^W x_R (+) ^R x_F``
    and ``Cov(^F e) = ^F J_R Cov(^R e_r) ^F J_R^T + Cov(^F e_m)``, the robot's error carried
    to F by ``differential_jacobian(^R x_F)``. Build a frame from several readings taken at
    one robot pose in R first (their robot error is one and the same), then call this once.

    Parameters
    ----------
    x_robot : array_like, shape (6,)
        ``^W x_R``, the robot (tool) frame as the robot reports it (m, rad).
    cov_robot : array_like, shape (6, 6)
        ``Cov(^R e_r)``, the robot positioning error in R.
    x_in_robot : array_like, shape (6,)
        ``^R x_F``, the measured frame in R.
    cov_in_robot : array_like, shape (6, 6)
        ``Cov(^F e_m)``, the measurement's own error in F.

    Returns
    -------
    x : ndarray, shape (6,)
    cov : ndarray, shape (6, 6)
    """
    x_robot = check_location(x_robot, "x_robot")
    cov_robot = check_covariance(cov_robot, "cov_robot")
    x_in_robot = check_location(x_in_robot, "x_in_robot")
    cov_in_robot = check_covariance(cov_in_robot, "cov_in_robot")
    j = differential_jacobian(x_in_robot)
    cov = j @ cov_robot @ j.T + cov_in_robot
    return oplus(x_robot, x_in_robot), 0.5 * (cov + cov.T)


def sensor_point(x_robot, cov_robot, x_mount, distance, distance_var, lateral_var=0.0):
    """The location and covariance of a sensed point, paper eq. (7).

    ``^W x_F = (^W x_R (+) ^R e_r) (+) (^R x_S (+) ^S x_F (+) ^F J_S ^S e_d)`` with
    ``^S x_F = (d, 0, 0, 0, 0, 0)``: the point frame F sits on the beam (the x axis of the
    sensor frame S) at the measured distance, with S's orientation, and

    ``Cov(^F e_s) = ^F J_R Cov(^R e_r) ^F J_R^T + ^F J_S Cov(^S e_d) ^F J_S^T``.

    Parameters
    ----------
    x_robot : array_like, shape (6,)
        ``^W x_R``: the robot (tool) frame R in the world W as the robot reports it (m, rad).
    cov_robot : array_like, shape (6, 6)
        ``Cov(^R e_r)``: the robot positioning error, in R.
    x_mount : array_like, shape (6,)
        ``^R x_S``: the sensor frame S in R (x along the beam).
    distance : float
        Measured range d (m), > 0.
    distance_var : float
        Variance of d (m^2), >= 0.
    lateral_var : float, optional
        Variance (m^2) of the point across the beam (S's y and z), e.g. from the spot size.

    Returns
    -------
    x_point : ndarray, shape (6,)
        ``^W x_F``.
    cov_point : ndarray, shape (6, 6)
        ``Cov(^F e_s)``.
    """
    x_robot = check_location(x_robot, "x_robot")
    cov_robot = check_covariance(cov_robot, "cov_robot")
    x_mount = check_location(x_mount, "x_mount")
    for name, value, low in (("distance", distance, 0.0), ("distance_var", distance_var, 0.0),
                             ("lateral_var", lateral_var, 0.0)):
        if not np.isfinite(value):
            raise ValueError(f"{name} is {value}, not a finite number")
        if value < low or (name == "distance" and value == 0.0):
            raise ValueError(f"{name} must be {'>' if name == 'distance' else '>='} 0, "
                             f"got {value}")
    x_sf = np.array([distance, 0.0, 0.0, 0.0, 0.0, 0.0])
    cov_device = np.diag([distance_var, lateral_var, lateral_var, 0.0, 0.0, 0.0])
    j_fs = differential_jacobian(x_sf)
    return sensed_frame(x_robot, cov_robot, oplus(x_mount, x_sf), j_fs @ cov_device @ j_fs.T)

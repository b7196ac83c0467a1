"""SPmodel geometry: locations with uncertainty for sensing and recognition.

A pure numpy library (no rclpy, no pybullet) following Sagüés & Montano, "Active sensing
strategies with non-contact compliant motions for constraint based recognition"
("Representing 3-D object geometric features", "Proximity sensor model", "Estimating
location of features", Appendix), the compounding of Smith, Self & Cheeseman (1988) and
the SPmodel of Tardós (1991-92) with binding matrices.

Conventions
-----------
Location vector
    ``x = (px, py, pz, psi, theta, phi)``, shape (6,): the origin of a frame F in a
    reference frame W (m) and the angles (rad) of ``R = Rz(phi) Ry(theta) Rx(psi)``, the
    rotation whose columns are F's axes in W. ``theta`` (pitch) in [-pi/2, pi/2]; the
    angles are singular at ``theta = +-pi/2`` (the x axis of F along W's z).
Composition
    ``oplus(x1, x2)`` is the location of frame 3 in frame 1 when ``x1`` locates frame 2
    in frame 1 and ``x2`` frame 3 in frame 2 (``T1 @ T2`` of homogeneous matrices);
    ``ominus(x)`` the location of frame 1 in frame 2 (``inv(T)``).
Differential location
    ``e = (dpx, dpy, dpz, dpsi, dtheta, dphi)``: a small location of the true frame in the
    estimated one, so that ``x = x_hat (+) e`` with ``e ~ N(0, Cov(e))``, in the frame's
    own axes (m, rad). Every covariance this module takes or returns is such a
    ``Cov(e)``, shape (6, 6), unless it says otherwise.
ROS pose covariance
    ``geometry_msgs/PoseWithCovariance.covariance`` perturbs the pose by a translation
    ``dp`` and a rotation vector ``dw`` in the *header* frame's fixed axes:
    ``p' = p + dp``, ``R' = exp([dw]) R``. To first order ``dp = R d`` and ``dw = R delta``
    for ``e = (d, delta)``, so ``Cov_ros = A Cov(e) A^T`` with ``A = diag(R, R)``: a linear,
    exact and invertible map (``to_pose_with_covariance``, ``from_pose_with_covariance``).
Binding matrix
    The rows of the identity that select the components of ``e`` a feature determines
    (Tardós): a vertex binds ``dpx dpy dpz``; an edge (x along it) ``dpy dpz dtheta
    dphi``; a plane (z along its outward normal) ``dpz dpsi dtheta``. The other
    components are the feature's degrees of freedom; their variances are not meaningful.

Arrays of locations
    ``oplus``, ``ominus``, their Jacobians, ``location_to_matrix`` and
    ``matrix_to_location`` also take stacks, shape (..., 6), and broadcast; the other
    functions take one location, shape (6,).

Bad input (a wrong shape, NaN or infinity, a covariance that is not symmetric positive
semi-definite, a pitch of +-90 deg where a Jacobian of the angles is needed, coincident
points, non-parallel features for a distance) raises ``ValueError`` saying which.
"""

from dataclasses import dataclass

import numpy as np

#: |cos(pitch)| below which the angles are taken as singular.
SINGULAR_COS = 1e-6
#: Relative tolerance of the symmetry and positive semi-definiteness checks.
COVARIANCE_TOLERANCE = 1e-9

VERTEX, EDGE, PLANE = 0, 1, 2  # the kinds, as april_interfaces/msg/Feature numbers them
KIND_NAMES = {VERTEX: "vertex", EDGE: "edge", PLANE: "plane"}

#: Indices of e each kind of feature binds (rows of its binding matrix).
BOUND_COMPONENTS = {
    VERTEX: (0, 1, 2),
    EDGE: (1, 2, 4, 5),
    PLANE: (2, 3, 4),
}


# --------------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------------

def _array(value, shape_tail: tuple, name: str, batch: bool) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if batch:
        ok = arr.ndim >= len(shape_tail) and arr.shape[arr.ndim - len(shape_tail):] == shape_tail
        expected = "(..., " + ", ".join(map(str, shape_tail)) + ")"
    else:
        ok = arr.shape == shape_tail
        expected = str(shape_tail)
    if not ok:
        raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} has a NaN or infinite value: {arr}")
    return arr


def check_location(x, name: str = "location", batch: bool = False) -> np.ndarray:
    """``x`` as a float array of shape (6,) (or (..., 6) with ``batch``), finite.

    Raises
    ------
    ValueError
        If the shape is wrong or a value is NaN or infinite.
    """
    return _array(x, (6,), name, batch)


def check_covariance(cov, name: str = "covariance", size: int = 6) -> np.ndarray:
    """``cov`` as a symmetric positive semi-definite float array of shape (size, size).

    Raises
    ------
    ValueError
        If the shape is wrong, a value is NaN or infinite, or the matrix is not symmetric
        or not positive semi-definite (within COVARIANCE_TOLERANCE of its largest entry).
    """
    c = _array(cov, (size, size), name, batch=False)
    scale = max(1.0, float(np.max(np.abs(c)))) if c.size else 1.0
    asym = float(np.max(np.abs(c - c.T)))
    if asym > COVARIANCE_TOLERANCE * scale:
        raise ValueError(f"{name} is not symmetric (largest |C - C^T| = {asym:.3g})")
    lowest = float(np.min(np.linalg.eigvalsh(0.5 * (c + c.T))))
    if lowest < -COVARIANCE_TOLERANCE * scale:
        raise ValueError(
            f"{name} is not positive semi-definite (smallest eigenvalue {lowest:.3g})"
        )
    return 0.5 * (c + c.T)


def _check_not_singular(x: np.ndarray, name: str) -> None:
    if np.any(np.abs(np.cos(x[..., 4])) < SINGULAR_COS):
        raise ValueError(
            f"{name} has a pitch of +-90 deg, where the yaw-pitch-roll angles are singular"
        )


# --------------------------------------------------------------------------------------------
# Rotations and frames
# --------------------------------------------------------------------------------------------

def skew(v) -> np.ndarray:
    """The cross-product matrix ``[v]x`` of v, shape (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def angles_to_rotation(angles) -> np.ndarray:
    """``Rz(phi) Ry(theta) Rx(psi)`` of ``angles = (psi, theta, phi)``, (..., 3) -> (..., 3, 3)."""
    a = np.asarray(angles, dtype=float)
    cx, sx = np.cos(a[..., 0]), np.sin(a[..., 0])
    cy, sy = np.cos(a[..., 1]), np.sin(a[..., 1])
    cz, sz = np.cos(a[..., 2]), np.sin(a[..., 2])
    r = np.empty(a.shape[:-1] + (3, 3))
    r[..., 0, 0] = cz * cy
    r[..., 0, 1] = cz * sy * sx - sz * cx
    r[..., 0, 2] = cz * sy * cx + sz * sx
    r[..., 1, 0] = sz * cy
    r[..., 1, 1] = sz * sy * sx + cz * cx
    r[..., 1, 2] = sz * sy * cx - cz * sx
    r[..., 2, 0] = -sy
    r[..., 2, 1] = cy * sx
    r[..., 2, 2] = cy * cx
    return r


def rotation_to_angles(r) -> np.ndarray:
    """The angles ``(psi, theta, phi)`` of a rotation matrix, (..., 3, 3) -> (..., 3).

    At pitch +-90 deg (gimbal lock) psi is set to 0 and phi carries the rotation.
    """
    r = np.asarray(r, dtype=float)
    cy = np.hypot(r[..., 0, 0], r[..., 1, 0])
    theta = np.arctan2(-r[..., 2, 0], cy)
    locked = cy < 1e-12
    psi = np.where(locked, 0.0, np.arctan2(r[..., 2, 1], r[..., 2, 2]))
    phi = np.where(locked, np.arctan2(-r[..., 0, 1], r[..., 1, 1]),
                   np.arctan2(r[..., 1, 0], r[..., 0, 0]))
    return np.stack([psi, theta, phi], axis=-1)


def location_to_matrix(x) -> np.ndarray:
    """The 4x4 homogeneous transform of location ``x``, (..., 6) -> (..., 4, 4)."""
    x = check_location(x, "x", batch=True)
    t = np.zeros(x.shape[:-1] + (4, 4))
    t[..., :3, :3] = angles_to_rotation(x[..., 3:])
    t[..., :3, 3] = x[..., :3]
    t[..., 3, 3] = 1.0
    return t


def matrix_to_location(t) -> np.ndarray:
    """The location vector of a 4x4 homogeneous transform, (..., 4, 4) -> (..., 6)."""
    t = np.asarray(t, dtype=float)
    return np.concatenate([t[..., :3, 3], rotation_to_angles(t[..., :3, :3])], axis=-1)


def _angle_rates(angles: np.ndarray) -> np.ndarray:
    """E(a): the world-frame rotation vector of a small change of the angles, dw = E da."""
    theta, phi = angles[..., 1], angles[..., 2]       # E does not depend on psi
    e = np.zeros(angles.shape[:-1] + (3, 3))
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    e[..., 0, 0], e[..., 0, 1] = cp * ct, -sp
    e[..., 1, 0], e[..., 1, 1] = sp * ct, cp
    e[..., 2, 0], e[..., 2, 2] = -st, 1.0
    return e


def _angle_rates_inverse(angles: np.ndarray) -> np.ndarray:
    """E(a)^-1 in closed form (singular at pitch +-90 deg)."""
    theta, phi = angles[..., 1], angles[..., 2]
    ct, tt, cp, sp = np.cos(theta), np.tan(theta), np.cos(phi), np.sin(phi)
    e = np.zeros(angles.shape[:-1] + (3, 3))
    e[..., 0, 0], e[..., 0, 1] = cp / ct, sp / ct
    e[..., 1, 0], e[..., 1, 1] = -sp, cp
    e[..., 2, 0], e[..., 2, 1], e[..., 2, 2] = cp * tt, sp * tt, 1.0
    return e


# --------------------------------------------------------------------------------------------
# Compounding (Smith, Self & Cheeseman) and its Jacobians
# --------------------------------------------------------------------------------------------

def oplus(x1, x2) -> np.ndarray:
    """Compose two locations: ``x1 (+) x2``.

    Parameters
    ----------
    x1 : array_like, shape (..., 6)
        Location of frame B in frame A (m, rad).
    x2 : array_like, shape (..., 6)
        Location of frame C in frame B (m, rad).

    Returns
    -------
    ndarray, shape (..., 6)
        Location of frame C in frame A.
    """
    x1 = check_location(x1, "x1", batch=True)
    x2 = check_location(x2, "x2", batch=True)
    r1 = angles_to_rotation(x1[..., 3:])
    p = x1[..., :3] + np.einsum("...ij,...j->...i", r1, x2[..., :3])
    r = r1 @ angles_to_rotation(x2[..., 3:])
    return np.concatenate([p, rotation_to_angles(r)], axis=-1)


def ominus(x) -> np.ndarray:
    """Invert a location: ``(-) x``, the location of frame A in frame B when x is B in A.

    Parameters
    ----------
    x : array_like, shape (..., 6)

    Returns
    -------
    ndarray, shape (..., 6)
    """
    x = check_location(x, "x", batch=True)
    rt = np.swapaxes(angles_to_rotation(x[..., 3:]), -1, -2)
    p = -np.einsum("...ij,...j->...i", rt, x[..., :3])
    return np.concatenate([p, rotation_to_angles(rt)], axis=-1)


def _composition_parts(x1, x2, differentiated: str):
    """Checked inputs, their composition, R1 and a zero Jacobian of the broadcast shape;
    refuses a singular pitch of the differentiated input or of the composition."""
    x1 = check_location(x1, "x1", batch=True)
    x2 = check_location(x2, "x2", batch=True)
    x3 = oplus(x1, x2)
    _check_not_singular(x1 if differentiated == "x1" else x2, differentiated)
    _check_not_singular(x3, "x1 (+) x2")
    shape = np.broadcast_shapes(x1.shape, x2.shape)[:-1]
    return x1, x2, x3, angles_to_rotation(x1[..., 3:]), np.zeros(shape + (6, 6))


def j1_oplus(x1, x2) -> np.ndarray:
    """Jacobian of ``x1 (+) x2`` with respect to ``x1``, shape (..., 6, 6).

    Raises
    ------
    ValueError
        If ``x1`` or the composition has a pitch of +-90 deg.
    """
    x1, x2, x3, r1, j = _composition_parts(x1, x2, "x1")
    e1 = _angle_rates(x1[..., 3:])
    j[..., :3, :3] = np.eye(3)
    j[..., :3, 3:] = -skew(np.einsum("...ij,...j->...i", r1, x2[..., :3])) @ e1
    j[..., 3:, 3:] = _angle_rates_inverse(x3[..., 3:]) @ e1
    return j


def j2_oplus(x1, x2) -> np.ndarray:
    """Jacobian of ``x1 (+) x2`` with respect to ``x2``, shape (..., 6, 6).

    Raises
    ------
    ValueError
        If ``x2`` or the composition has a pitch of +-90 deg.
    """
    x1, x2, x3, r1, j = _composition_parts(x1, x2, "x2")
    j[..., :3, :3] = r1
    j[..., 3:, 3:] = _angle_rates_inverse(x3[..., 3:]) @ r1 @ _angle_rates(x2[..., 3:])
    return j


def j_ominus(x) -> np.ndarray:
    """Jacobian of ``(-) x`` with respect to ``x``, shape (..., 6, 6).

    Raises
    ------
    ValueError
        If ``x`` or its inverse has a pitch of +-90 deg.
    """
    x = check_location(x, "x", batch=True)
    xi = ominus(x)
    _check_not_singular(x, "x")
    _check_not_singular(xi, "(-) x")
    rt = np.swapaxes(angles_to_rotation(x[..., 3:]), -1, -2)
    e = _angle_rates(x[..., 3:])
    j = np.zeros(x.shape[:-1] + (6, 6))
    j[..., :3, :3] = -rt
    j[..., :3, 3:] = -rt @ skew(x[..., :3]) @ e
    j[..., 3:, 3:] = -_angle_rates_inverse(xi[..., 3:]) @ rt @ e
    return j


def differential_jacobian(x) -> np.ndarray:
    """The Jacobian ``^F J_W`` that carries a differential location from W to F.

    For ``x = ^W x_F``, a small location ``^W e`` applied in W (``^W e (+) x``) equals
    ``x (+) ^F e`` with ``^F e = ^F J_W ^W e`` (Paul 1981; the paper's ``^F J_W``). It is
    the adjoint of ``(-) x``: ``[[R^T, -R^T [p]x], [0, R^T]]``; it has no singularity.

    Parameters
    ----------
    x : array_like, shape (6,)
        Location of F in W (m, rad).

    Returns
    -------
    ndarray, shape (6, 6)
    """
    x = check_location(x, "x")
    rt = angles_to_rotation(x[3:]).T
    j = np.zeros((6, 6))
    j[:3, :3] = rt
    j[:3, 3:] = -rt @ skew(x[:3])
    j[3:, 3:] = rt
    return j


def _rotation_blocks(r: np.ndarray) -> np.ndarray:
    a = np.zeros((6, 6))
    a[:3, :3] = r
    a[3:, 3:] = r
    return a


# --------------------------------------------------------------------------------------------
# ROS PoseWithCovariance
# --------------------------------------------------------------------------------------------

def rotation_to_quaternion(r) -> np.ndarray:
    """Unit quaternion ``(qx, qy, qz, qw)`` of a rotation matrix (qw >= 0)."""
    r = np.asarray(r, dtype=float)
    trace = np.trace(r)
    if trace > 0.0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def quaternion_to_rotation(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(qx, qy, qz, qw)``."""
    x, y, z, w = np.asarray(q, dtype=float)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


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
    a = _rotation_blocks(r)
    return x[:3].copy(), rotation_to_quaternion(r), a @ cov @ a.T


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
    p = _array(position, (3,), "position", batch=False)
    q = _array(quaternion, (4,), "quaternion", batch=False)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f"quaternion {q} is not a unit quaternion (norm {norm:.6g})")
    c = np.asarray(ros_covariance, dtype=float)
    if c.shape == (36,):
        c = c.reshape(6, 6)
    c = check_covariance(c, "ros_covariance")
    r = quaternion_to_rotation(q / norm)
    a = _rotation_blocks(r)
    return np.concatenate([p, rotation_to_angles(r)]), a.T @ c @ a


# --------------------------------------------------------------------------------------------
# Proximity sensor model (eq. 7)
# --------------------------------------------------------------------------------------------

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


# --------------------------------------------------------------------------------------------
# Edges (eqs. 8-11)
# --------------------------------------------------------------------------------------------

def _point_position_jacobian(x: np.ndarray) -> np.ndarray:
    """d(world position of F) / d(^F e): (R 0), shape (3, 6)."""
    j = np.zeros((3, 6))
    j[:, :3] = angles_to_rotation(x[3:])
    return j


def edge_jacobians(p1, p2):
    """The paper's ``F1*`` and ``F2*``: derivatives of eq. (8) by the two location vectors.

    Parameters
    ----------
    p1, p2 : array_like, shape (3,)
        Positions of the two sensed points in W (m).

    Returns
    -------
    f1_star, f2_star : ndarray, shape (6, 6)
        Rows: the edge location (px, py, pz, psi, alpha, beta); columns: the point location.
        Rows 5 and 6 hold ``f51 f52 f53`` and ``f61 f62 0`` (negated in ``f2_star``).
    """
    (x1, y1, z1), (x2, y2, z2) = np.asarray(p1, float), np.asarray(p2, float)
    d1 = (x2 - x1) ** 2 + (y2 - y1) ** 2
    d2 = d1 + (z2 - z1) ** 2
    if d2 < 1e-18:
        raise ValueError("the two points of the edge coincide")
    if d1 < 1e-12 * d2:
        raise ValueError("the edge is vertical: its pitch is +-90 deg, where the angles "
                         "of eq. (8) are singular")
    sd1 = np.sqrt(d1)
    f51 = (x1 - x2) * (z2 - z1) / (sd1 * d2)
    f52 = (y2 - y1) * (z1 - z2) / (sd1 * d2)
    f53 = sd1 / d2
    f61 = (y2 - y1) / d1
    f62 = (x1 - x2) / d1
    f1 = np.zeros((6, 6))
    f1[:3, :3] = np.eye(3)
    f1[4, :3] = (f51, f52, f53)
    f1[5, :3] = (f61, f62, 0.0)
    f2 = np.zeros((6, 6))
    f2[4, :3] = (-f51, -f52, -f53)
    f2[5, :3] = (-f61, -f62, 0.0)
    return f1, f2


def edge_from_points(x1, cov1, x2, cov2):
    """The edge frame through two sensed points and its covariance, eqs. (8)-(11).

    The frame is ``(p1, 0, alpha, beta)``: origin at the first point, x axis towards the
    second, no roll. ``Cov(^E e) = F1 Cov(^P1 e) F1^T + F2 Cov(^P2 e) F2^T`` with
    ``Fi = J2(+){x_E, 0}^-1 Fi* J2(+){x_Pi, 0}``; only the points' positions enter.

    Parameters
    ----------
    x1, x2 : array_like, shape (6,)
        The point frames in W (m, rad), e.g. from ``sensor_point``.
    cov1, cov2 : array_like, shape (6, 6)
        Their Cov(e), each in its own frame.

    Returns
    -------
    x_edge : ndarray, shape (6,)
    cov_edge : ndarray, shape (6, 6)
        Cov of the edge's differential location in the edge frame. Roll is the edge's
        degree of freedom (0 by eq. 8); the dpsi variance it carries comes from keeping
        roll 0 while alpha and beta move, and is not information about the edge.

    Raises
    ------
    ValueError
        For coincident points or a vertical edge (pitch +-90 deg).
    """
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    p1, p2 = x1[:3], x2[:3]
    f1_star, f2_star = edge_jacobians(p1, p2)
    d = p2 - p1
    alpha = np.arctan2(p1[2] - p2[2], np.hypot(d[0], d[1]))
    beta = np.arctan2(d[1], d[0])
    x_edge = np.array([p1[0], p1[1], p1[2], 0.0, alpha, beta])
    j_edge_inv = np.linalg.inv(j2_oplus(x_edge, np.zeros(6)))
    # J2(+){x_P, 0}: only its position rows meet the non-zero columns of Fi*, and those are
    # (R 0) for any orientation, so point frames at pitch +-90 deg are fine here.
    g1 = j_edge_inv @ f1_star[:, :3] @ _point_position_jacobian(x1)
    g2 = j_edge_inv @ f2_star[:, :3] @ _point_position_jacobian(x2)
    cov = g1 @ cov1 @ g1.T + g2 @ cov2 @ g2.T
    return x_edge, 0.5 * (cov + cov.T)


# --------------------------------------------------------------------------------------------
# Planes (Fig. 3, eqs. 12-14)
# --------------------------------------------------------------------------------------------

def frame_from_point_pair(x_a, cov_a, x_b, cov_b, x_axis_hint=None):
    """The frame F of Fig. 3b from the two points the frontal sensors measure at once.

    Origin in the middle of the points, z axis from ``a`` to ``b``, x axis as near the
    hint as orthogonality allows. Only the points' positions carry uncertainty; the hint
    is taken as exact. The two errors are taken as independent: for two readings at one
    robot pose, build the pair in the robot frame (``sensor_point`` with the identity
    and a zero covariance for the robot) and bring it to W with ``sensed_frame``.

    Parameters
    ----------
    x_a, x_b : array_like, shape (6,)
        Point frames in W (m, rad), e.g. from ``sensor_point``.
    cov_a, cov_b : array_like, shape (6, 6)
        Their Cov(e).
    x_axis_hint : array_like, shape (3,), optional
        A direction in W; by default the mean of the two point frames' x axes (the beams).

    Returns
    -------
    x_frame : ndarray, shape (6,)
    cov_frame : ndarray, shape (6, 6)
    """
    x_a, x_b = check_location(x_a, "x_a"), check_location(x_b, "x_b")
    cov_a, cov_b = check_covariance(cov_a, "cov_a"), check_covariance(cov_b, "cov_b")
    pa, pb = x_a[:3], x_b[:3]
    length = float(np.linalg.norm(pb - pa))
    if length < 1e-9:
        raise ValueError("the two points of the pair coincide")
    z = (pb - pa) / length
    if x_axis_hint is None:
        hint = angles_to_rotation(x_a[3:])[:, 0] + angles_to_rotation(x_b[3:])[:, 0]
    else:
        hint = _array(x_axis_hint, (3,), "x_axis_hint", batch=False)
    h_perp = hint - (hint @ z) * z
    h_norm = float(np.linalg.norm(h_perp))
    if h_norm < 1e-6 * max(1.0, float(np.linalg.norm(hint))):
        raise ValueError("the x axis hint is parallel to the line between the points")
    x_axis = h_perp / h_norm
    y_axis = np.cross(z, x_axis)
    r = np.column_stack([x_axis, y_axis, z])
    origin = 0.5 * (pa + pb)
    # First-order change of the frame, in its own axes, with the points' world positions.
    dz = (np.eye(3) - np.outer(z, z)) / length                  # dz / d(pb - pa)
    rot = np.vstack([-y_axis @ dz, x_axis @ dz, -(hint @ z) / h_norm * (y_axis @ dz)])
    g_b = np.zeros((6, 3))
    g_b[:3] = 0.5 * r.T
    g_b[3:] = rot
    g_a = g_b.copy()
    g_a[3:] = -rot
    ja = g_a @ _point_position_jacobian(x_a)
    jb = g_b @ _point_position_jacobian(x_b)
    cov = ja @ cov_a @ ja.T + jb @ cov_b @ jb.T
    return np.concatenate([origin, rotation_to_angles(r)]), 0.5 * (cov + cov.T)


#: The 90 deg rotation about z of the paper's plane construction.
QUARTER_TURN_Z = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2])
#: Half turns about a frame's own x and z axes (a plane's flip, an edge's symmetry).
HALF_TURN_X = np.array([0.0, 0.0, 0.0, np.pi, 0.0, 0.0])
HALF_TURN_Z = np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi])


def move_frame(x, cov, motion):
    """The same uncertain frame moved by an exact location in its own axes.

    ``x (+) motion``, with ``Cov(e)`` carried to the moved frame by
    ``differential_jacobian(motion)``: exact, as the motion has no error.

    Parameters
    ----------
    x : array_like, shape (6,)
    cov : array_like, shape (6, 6)
        Cov(e) of x, in x's frame.
    motion : array_like, shape (6,)
        The moved frame in x's frame (m, rad).

    Returns
    -------
    x_moved : ndarray, shape (6,)
    cov_moved : ndarray, shape (6, 6)
    """
    j = differential_jacobian(motion)
    return oplus(x, motion), j @ np.asarray(cov, dtype=float) @ j.T


def plane_from_frames(x1, cov1, x2, cov2, outward=None, paper_covariance=False):
    """The plane frame S from the frames F1 and F2 of Fig. 3, eqs. (12)-(14).

    The orientation is the paper's: ``^W x_S = ^W x_F1 (+) R (+) ^F1 x_F2``, ``R`` a 90 deg
    turn about z, ``^F1 x_F2 = (-) ^W x_F1 (+) ^W x_F2``: F2 turned 90 deg about the z axis
    of F1. With the z axes of F1 and F2 along two crossing directions of the surface, the
    z axis of S is their cross product, the plane's normal. The origin is F1's, one of the
    sensed (middle) points, as the paper's text asks: the same as the paper's formula when
    F1 and F2 share their origin (the quarter turn is about the tool axis through it), and
    still on the plane when they do not.

    The covariance is the first-order propagation of both frames' errors:
    ``e_S = G1 e_F1 + G2 e_F2`` with, for rotations, ``delta_S = delta_2 + R12^T (Rz^T - I)
    delta_1`` (``R12`` the rotation of ``^F1 x_F2``) and, for the origin, ``d_S = R_S^T R_1
    d_1``. The paper writes ``Cov(^S e) = ^F2 J_F1 Cov(^F1 e) ^F2 J_F1^T + Cov(^F2 e)``,
    which leaves out the error of the leading ``^W x_F1``; ``paper_covariance=True``
    returns that form for comparison (docs/spmodel.md shows its Monte Carlo consistency).

    Parameters
    ----------
    x1, x2 : array_like, shape (6,)
        ``^W x_F1``, ``^W x_F2`` (m, rad).
    cov1, cov2 : array_like, shape (6, 6)
        Their Cov(e).
    outward : array_like, shape (3,), optional
        A direction in W out of the object's face. If the constructed normal points the
        other way the frame is turned 180 deg about its x axis (exactly, with its
        covariance), so that z is the outward normal.
    paper_covariance : bool, optional

    Returns
    -------
    x_plane : ndarray, shape (6,)
    cov_plane : ndarray, shape (6, 6)
    """
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    r1 = angles_to_rotation(x1[3:])
    r2 = angles_to_rotation(x2[3:])
    if np.linalg.norm(np.cross(r1[:, 2], r2[:, 2])) < 1e-3:
        raise ValueError("the z axes of F1 and F2 are parallel: they do not span a plane")
    rz = angles_to_rotation(QUARTER_TURN_Z[3:])
    r12 = r1.T @ r2
    r_s = r1 @ rz @ r12
    x_plane = np.concatenate([x1[:3], rotation_to_angles(r_s)])
    if paper_covariance:
        x12 = oplus(ominus(x1), x2)
        g1, g2 = -differential_jacobian(x12), np.eye(6)
    else:
        g1, g2 = np.zeros((6, 6)), np.zeros((6, 6))
        g1[:3, :3] = r_s.T @ r1
        g1[3:, 3:] = r12.T @ (rz.T - np.eye(3))
        g2[3:, 3:] = np.eye(3)
    cov = g1 @ cov1 @ g1.T + g2 @ cov2 @ g2.T
    if outward is not None:
        out = _array(outward, (3,), "outward", batch=False)
        if r_s[:, 2] @ out < 0.0:
            x_plane, cov = move_frame(x_plane, cov, HALF_TURN_X)
    return x_plane, 0.5 * (cov + cov.T)


# --------------------------------------------------------------------------------------------
# Vertices
# --------------------------------------------------------------------------------------------

def vertex_from_features(features):
    """The vertex where sensed edges (and planes) meet, with its covariance.

    The point nearest, in least squares, to every edge line and plane given:
    ``v = A^-1 b`` with ``A = sum Q_i``, ``b = sum Q_i o_i``, ``Q = I - u u^T`` for an edge
    (origin o, direction u = x axis) and ``Q = n n^T`` for a plane (normal n = z axis).
    Its first-order covariance comes from the features' Cov(e) through the analytic
    derivative of v by each feature's origin and axis.

    Parameters
    ----------
    features : sequence of (kind, x, cov)
        ``kind`` EDGE or PLANE, ``x`` shape (6,) in W, ``cov`` shape (6, 6). At least two
        edges, or edges and planes whose directions fix a point.

    Returns
    -------
    x_vertex : ndarray, shape (6,)
        Origin at the vertex, axes along W's (orientation is a vertex's degree of freedom).
    cov_vertex : ndarray, shape (6, 6)
        Position block: the vertex's covariance in W; the orientation blocks are zero.
    """
    items = list(features)
    if len(items) < 2:
        raise ValueError(f"a vertex needs at least two features, got {len(items)}")
    parsed = []
    for i, item in enumerate(items):
        if len(item) != 3:
            raise ValueError(f"feature {i} must be (kind, x, cov)")
        kind, x, cov = item
        if kind not in (EDGE, PLANE):
            raise ValueError(f"feature {i}: a vertex is computed from edges and planes, "
                             f"not a {KIND_NAMES.get(kind, repr(kind))}")
        x = check_location(x, f"feature {i} location")
        cov = check_covariance(cov, f"feature {i} covariance")
        r = angles_to_rotation(x[3:])
        axis = r[:, 0] if kind == EDGE else r[:, 2]
        q = np.eye(3) - np.outer(axis, axis) if kind == EDGE else np.outer(axis, axis)
        parsed.append((kind, x[:3], r, axis, q, cov))
    a = sum(item[4] for item in parsed)
    if np.linalg.cond(a) > 1e8:
        raise ValueError("the features do not meet in a single point (they are parallel)")
    a_inv = np.linalg.inv(a)
    v = a_inv @ sum(q @ o for _, o, _, _, q, _ in parsed)
    cov_v = np.zeros((3, 3))
    for kind, o, r, axis, q, cov in parsed:
        w = o - v
        # dv = A^-1 (Q do + dQ (o - v)), do = R d, d(axis) = R (delta x e_axis)
        g = np.zeros((3, 6))
        g[:, :3] = a_inv @ q @ r
        local_axis = np.eye(3)[0 if kind == EDGE else 2]
        d_axis = -r @ skew(local_axis)                      # d(axis) / d(delta)
        sign = -1.0 if kind == EDGE else 1.0
        d_q_w = sign * (np.outer(axis, w) @ d_axis + (axis @ w) * d_axis)
        g[:, 3:] = a_inv @ d_q_w
        cov_v += g @ cov @ g.T
    cov_out = np.zeros((6, 6))
    cov_out[:3, :3] = 0.5 * (cov_v + cov_v.T)
    return np.concatenate([v, np.zeros(3)]), cov_out


# --------------------------------------------------------------------------------------------
# Binding matrices and the EKF (Tardós)
# --------------------------------------------------------------------------------------------

def binding_matrix(kind: int) -> np.ndarray:
    """The self-binding matrix of a feature kind: the rows of I6 it determines.

    Returns
    -------
    ndarray, shape (k, 6)
        k = 3 for a vertex (dpx dpy dpz), 4 for an edge (dpy dpz dtheta dphi), 3 for a
        plane (dpz dpsi dtheta).
    """
    if kind not in BOUND_COMPONENTS:
        raise ValueError(f"unknown feature kind {kind!r} (VERTEX=0, EDGE=1, PLANE=2)")
    return np.eye(6)[list(BOUND_COMPONENTS[kind])]


def symmetric_alternative(kind: int, x) -> np.ndarray:
    """The same feature's frame turned by its symmetry: an edge 180 deg about its z axis."""
    if kind != EDGE:
        raise ValueError(f"a {KIND_NAMES.get(kind, kind)} has no symmetry of its frame here")
    return oplus(check_location(x, "x"), HALF_TURN_Z)


@dataclass(frozen=True)
class Fusion:
    """The outcome of ``ekf_fuse``.

    Attributes
    ----------
    x : ndarray, shape (6,)
        The fused feature location in W.
    cov : ndarray, shape (6, 6)
        Its Cov(e) (bound block updated; free components kept from the previous estimate).
    mahalanobis2 : float
        Squared Mahalanobis distance of the innovation (chi-square with ``dof`` degrees):
        large values say the two are not the same feature.
    dof : int
        Number of bound components.
    """

    x: np.ndarray
    cov: np.ndarray
    mahalanobis2: float
    dof: int


def ekf_fuse(kind: int, x_prev, cov_prev, x_obs, cov_obs) -> Fusion:
    """Fuse a new observation of a feature with a previous estimate (EKF, SPmodel).

    The pairing says the two frames agree in the bound components:
    ``B x_PO = 0`` with ``x_PO = (-) x_prev (+) x_obs``. Linearized about the estimates,
    ``x_PO ~ x_PO_hat + J2(+){x_PO_hat, 0} (e_obs - ^O J_P e_prev)``; the state is the
    bound part ``p = B e_prev`` of the previous estimate's differential location. An edge
    observed in the opposite direction is turned by its symmetry first.

    Parameters
    ----------
    kind : int
        VERTEX, EDGE or PLANE.
    x_prev, x_obs : array_like, shape (6,)
        The previous estimate and the new observation, in W.
    cov_prev, cov_obs : array_like, shape (6, 6)
        Their Cov(e). The previous estimate's bound block must be positive definite.

    Returns
    -------
    Fusion
    """
    b = binding_matrix(kind)
    x_prev, x_obs = check_location(x_prev, "x_prev"), check_location(x_obs, "x_obs")
    cov_prev = check_covariance(cov_prev, "cov_prev")
    cov_obs = check_covariance(cov_obs, "cov_obs")
    if kind == EDGE:
        if angles_to_rotation(x_prev[3:])[:, 0] @ angles_to_rotation(x_obs[3:])[:, 0] < 0:
            x_obs, cov_obs = move_frame(x_obs, cov_obs, HALF_TURN_Z)
    elif kind == PLANE:
        if angles_to_rotation(x_prev[3:])[:, 2] @ angles_to_rotation(x_obs[3:])[:, 2] < 0:
            raise ValueError("the planes face opposite ways: they are not the same plane")
    x_po = oplus(ominus(x_prev), x_obs)
    if abs(np.cos(x_po[4])) < SINGULAR_COS:
        raise ValueError("the observation is turned 90 deg from the previous estimate: "
                         "not the same feature")
    j2 = j2_oplus(x_po, np.zeros(6))
    p_cov = b @ cov_prev @ b.T
    h = -b @ j2 @ differential_jacobian(x_po) @ b.T
    g = b @ j2
    s = h @ p_cov @ h.T + g @ cov_obs @ g.T
    innovation = -(b @ x_po)
    try:
        s_inv = np.linalg.inv(s)
    except np.linalg.LinAlgError:
        raise ValueError("the innovation covariance is singular: both estimates are "
                         "exact in a bound component") from None
    gain = p_cov @ h.T @ s_inv
    p_hat = gain @ innovation
    p_cov_new = (np.eye(len(b)) - gain @ h) @ p_cov
    x_new = oplus(x_prev, b.T @ p_hat)
    free = np.eye(6) - b.T @ b
    cov_new = b.T @ (0.5 * (p_cov_new + p_cov_new.T)) @ b + free @ cov_prev @ free
    return Fusion(x_new, cov_new, float(innovation @ s_inv @ innovation), len(b))


def bound_error(kind: int, x_est, x_true) -> np.ndarray:
    """The error of an estimate in the components its feature binds.

    ``x_true = x_est (+) e`` for the true frame taken, along the feature's degrees of
    freedom, nearest the estimate: the foot of the estimate's origin on the true plane or
    line, and the orientation whose free rotation matches the estimate's. To first order,
    ``B e`` for that frame.

    Parameters
    ----------
    kind : int
        VERTEX, EDGE or PLANE.
    x_est : array_like, shape (6,)
        The estimate in W (m, rad).
    x_true : array_like, shape (6,)
        Any frame of the true feature in W, in the conventions of ``kind``: origin at the
        vertex, or on the edge's line with x along it (either way), or on the plane with z
        along its outward normal.

    Returns
    -------
    ndarray, shape (k,)
        ``B e`` in the estimate's frame (m, rad): dpx dpy dpz for a vertex, dpy dpz dtheta
        dphi for an edge, dpz dpsi dtheta for a plane.
    """
    b = binding_matrix(kind)
    x_est, x_true = check_location(x_est, "x_est"), check_location(x_true, "x_true")
    r_est, r_true = angles_to_rotation(x_est[3:]), angles_to_rotation(x_true[3:])
    offset = x_true[:3] - x_est[:3]
    e = np.zeros(6)
    if kind == VERTEX:
        e[:3] = r_est.T @ offset
    elif kind == EDGE:
        u = r_est.T @ r_true[:, 0]
        u = u if u[0] >= 0 else -u                    # an edge's direction is either way
        e[[4, 5]] = np.arctan2(-u[2], np.hypot(u[0], u[1])), np.arctan2(u[1], u[0])
        line = r_est.T @ offset                        # a point of the true line
        e[:3] = line - (line @ u) / (u @ u) * u        # its nearest point to the origin
    else:
        n = r_est.T @ r_true[:, 2]
        e[3], e[4] = np.arctan2(-n[1], np.hypot(n[0], n[2])), np.arctan2(n[0], n[2])
        e[2] = (r_est.T @ offset) @ n / n[2]           # along the estimate's z to the plane
    return b @ e


def nees(kind: int, x_est, cov_est, x_true) -> float:
    """Normalised estimation error squared over the bound components.

    ``e_B^T (B Cov(e) B^T)^-1 e_B`` with ``e_B = bound_error(kind, x_est, x_true)``:
    chi-square with as many degrees of freedom as the kind binds (3, 4, 3) when the
    estimate is consistent.

    Parameters
    ----------
    kind : int
    x_est : array_like, shape (6,)
    cov_est : array_like, shape (6, 6)
        Cov(e) of the estimate; its bound block must be positive definite.
    x_true : array_like, shape (6,)

    Returns
    -------
    float
    """
    b = binding_matrix(kind)
    cov_b = b @ check_covariance(cov_est, "cov_est") @ b.T
    e_b = bound_error(kind, x_est, x_true)
    try:
        return float(e_b @ np.linalg.solve(cov_b, e_b))
    except np.linalg.LinAlgError:
        raise ValueError("the bound block of cov_est is singular") from None


# --------------------------------------------------------------------------------------------
# Constraints between features (Montano 1991b)
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Constraint:
    """A geometric relation between sensed features, with its first-order variance.

    Attributes
    ----------
    value : float
        m for lengths and distances, rad for angles.
    variance : float
        m^2 or rad^2.
    lower_bound : bool
        True when ``value`` bounds the true value from below (an edge sensed only in part).
    """

    value: float
    variance: float
    lower_bound: bool = False

    @property
    def std(self) -> float:
        return float(np.sqrt(self.variance))


def _world_position_cov(x: np.ndarray, cov: np.ndarray) -> np.ndarray:
    j = _point_position_jacobian(x)
    return j @ cov @ j.T


def edge_length(x1, cov1, x2, cov2, whole_edge: bool = True) -> Constraint:
    """The length between two sensed points of an edge.

    Parameters
    ----------
    x1, x2 : array_like, shape (6,)
        Point frames in W (m, rad); only the positions count.
    cov1, cov2 : array_like, shape (6, 6)
    whole_edge : bool
        False when the points were not at the edge's ends: the length is then a lower
        bound of the edge's.
    """
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    d = x2[:3] - x1[:3]
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        raise ValueError("the two points of the edge coincide")
    u = d / length
    var = u @ (_world_position_cov(x1, cov1) + _world_position_cov(x2, cov2)) @ u
    return Constraint(length, float(var), lower_bound=not whole_edge)


def _axis_and_jacobian(x: np.ndarray, index: int):
    """A frame axis in W and its derivative by the frame's differential location (3, 6)."""
    r = angles_to_rotation(x[3:])
    j = np.zeros((3, 6))
    j[:, 3:] = -r @ skew(np.eye(3)[index])
    return r[:, index], j


def _angle_between(u1, j1, cov1, u2, j2, cov2, lines: bool) -> Constraint:
    c = float(u1 @ u2)
    sign = 1.0
    if lines and c < 0.0:
        c, sign = -c, -1.0
    cross = np.cross(u1, u2)
    s = float(np.linalg.norm(cross))
    angle = float(np.arctan2(s, c))
    if s > 1e-6:
        # d(angle) = -(u2 du1 + u1 du2) / sin(angle), with the sign of a line flip
        g1 = -sign * (u2 @ j1) / s
        g2 = -sign * (u1 @ j2) / s
        var = g1 @ cov1 @ g1 + g2 @ cov2 @ g2
    else:
        # Parallel: the angle is the norm of the small rotation between the axes; its
        # first-order variance is the mean square of that 2-D vector.
        cov_du = j1 @ cov1 @ j1.T + j2 @ cov2 @ j2.T
        var = float(np.trace((np.eye(3) - np.outer(u1, u1)) @ cov_du))
    return Constraint(angle, float(var))


def angle_between_planes(x1, cov1, x2, cov2) -> Constraint:
    """The angle between two planes' outward normals (rad, in [0, pi])."""
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    n1, j1 = _axis_and_jacobian(x1, 2)
    n2, j2 = _axis_and_jacobian(x2, 2)
    return _angle_between(n1, j1, cov1, n2, j2, cov2, lines=False)


def angle_between_edges(x1, cov1, x2, cov2) -> Constraint:
    """The angle between two edge lines (rad, in [0, pi/2]: an edge has no direction)."""
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    u1, j1 = _axis_and_jacobian(x1, 0)
    u2, j2 = _axis_and_jacobian(x2, 0)
    return _angle_between(u1, j1, cov1, u2, j2, cov2, lines=True)


#: Largest angle (rad) between features still taken as parallel for a distance.
PARALLEL_TOLERANCE = np.deg2rad(5.0)


def _require_parallel(u1, u2, what: str, tolerance: float) -> None:
    angle = float(np.arccos(np.clip(abs(u1 @ u2), -1.0, 1.0)))
    if angle > tolerance:
        raise ValueError(f"the {what} are not parallel ({np.rad2deg(angle):.2f} deg apart, "
                         f"tolerance {np.rad2deg(tolerance):.2f} deg)")


def distance_between_parallel_planes(x1, cov1, x2, cov2,
                                     tolerance: float = PARALLEL_TOLERANCE) -> Constraint:
    """The distance from plane 1 to the origin of plane 2 along plane 1's normal (m, >= 0).

    Raises
    ------
    ValueError
        If the normals are more than ``tolerance`` rad from parallel.
    """
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    n1, jn1 = _axis_and_jacobian(x1, 2)
    n2, _ = _axis_and_jacobian(x2, 2)
    _require_parallel(n1, n2, "planes", tolerance)
    w = x2[:3] - x1[:3]
    signed = float(n1 @ w)
    g1 = w @ jn1 - n1 @ _point_position_jacobian(x1)
    g2 = n1 @ _point_position_jacobian(x2)
    var = g1 @ cov1 @ g1 + g2 @ cov2 @ g2
    return Constraint(abs(signed), float(var))


def distance_between_parallel_edges(x1, cov1, x2, cov2,
                                    tolerance: float = PARALLEL_TOLERANCE) -> Constraint:
    """The distance from edge line 1 to the origin of edge 2 (m, > 0).

    Raises
    ------
    ValueError
        If the edges are more than ``tolerance`` rad from parallel, or the distance is 0.
    """
    x1, x2 = check_location(x1, "x1"), check_location(x2, "x2")
    cov1, cov2 = check_covariance(cov1, "cov1"), check_covariance(cov2, "cov2")
    u1, ju1 = _axis_and_jacobian(x1, 0)
    u2, _ = _axis_and_jacobian(x2, 0)
    _require_parallel(u1, u2, "edges", tolerance)
    w = x2[:3] - x1[:3]
    p1 = np.eye(3) - np.outer(u1, u1)
    perp = p1 @ w
    dist = float(np.linalg.norm(perp))
    if dist < 1e-9:
        raise ValueError("the edges lie on one line: their distance is 0")
    k = perp / dist
    # k . d(perp) = k P1 dw - (u1 . w)(k . du1), as k is normal to u1
    g1 = -k @ p1 @ _point_position_jacobian(x1) - (u1 @ w) * (k @ ju1)
    g2 = k @ p1 @ _point_position_jacobian(x2)
    var = g1 @ cov1 @ g1 + g2 @ cov2 @ g2
    return Constraint(dist, float(var))
